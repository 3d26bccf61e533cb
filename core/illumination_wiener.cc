// Reflectance by Wiener filtering (thesis §2.6, Shakeri et al.).
//
// With f = log V = log R + log L, the luminance eta = log L is the Wiener
// estimate of the smooth part of f along a line: (zeta I + D^T D) eta = zeta f,
// D the forward difference, so zeta I + D^T D is tridiagonal with -1 off the
// diagonal and zeta + [1, 2, ..., 2, 1] on it. It is symmetric and strictly
// diagonally dominant, so the Thomas algorithm (LU without pivoting) is
// stable. Its factors depend only on the line length, so they are computed
// once per length and every line reuses them; all columns are solved side by
// side (one row of the image per step, which vectorises), and rows are
// solved as the columns of the transposed image.
#include <array>
#include <cmath>
#include <vector>

#include "core/illumination_internal.h"
#include "core/illumination_simd.h"
#include "opencv2/imgproc.hpp"

namespace topos::illumination_internal {
namespace {

// w[i] = 1 / (pivot i) of the LU factorisation of zeta I + D^T D (size n).
// The forward sweep is d'[i] = (d[i] + d'[i-1]) w[i], the backward one
// x[i] = d'[i] + w[i] x[i+1] (the off-diagonal is -1 everywhere).
std::vector<float> ThomasPivotInverses(int n, double zeta) {
  std::vector<float> w(n);
  if (n == 1) {  // D is empty: zeta eta = zeta f
    w[0] = static_cast<float>(1.0 / zeta);
    return w;
  }
  double previous = 0.0;  // w[i-1] in double, to keep the recurrence exact-ish
  for (int i = 0; i < n; ++i) {
    const double diagonal = zeta + ((i == 0 || i == n - 1) ? 1.0 : 2.0);
    const double pivot = diagonal - previous;  // minus a[i] * c'[i-1] = w[i-1]
    previous = 1.0 / pivot;
    w[i] = static_cast<float>(previous);
  }
  return w;
}

// Solves every column of `f` (CV_32FC1) into `eta` (allocated if needed; may
// be `f` itself): (zeta I + D^T D) eta_col = zeta f_col.
void SolveColumns(const cv::Mat& f, double zeta, cv::Mat& eta) {
  const int n = f.rows;
  const int width = f.cols;
  const std::vector<float> w = ThomasPivotInverses(n, zeta);
  const float z = static_cast<float>(zeta);
  eta.create(f.size(), CV_32FC1);  // no-op when eta is f
  const cv::v_float32x4 vz = cv::v_setall_f32(z);
  for (int i = 0; i < n; ++i) {  // forward sweep: d'[i] = (zeta f[i] + d'[i-1]) w[i]
    const float* fi = f.ptr<float>(i);
    const float* prev = i > 0 ? eta.ptr<float>(i - 1) : nullptr;
    float* ei = eta.ptr<float>(i);
    const float wi = w[i];
    const cv::v_float32x4 vw = cv::v_setall_f32(wi);
    int x = 0;
    if (prev == nullptr) {
      for (; x <= width - 4; x += 4) cv::v_store(ei + x, vz * cv::v_load(fi + x) * vw);
      for (; x < width; ++x) ei[x] = z * fi[x] * wi;
      continue;
    }
    for (; x <= width - 4; x += 4) {
      cv::v_store(ei + x, cv::v_muladd(vz, cv::v_load(fi + x), cv::v_load(prev + x)) * vw);
    }
    for (; x < width; ++x) ei[x] = (z * fi[x] + prev[x]) * wi;
  }
  for (int i = n - 2; i >= 0; --i) {  // backward sweep: x[i] = d'[i] + w[i] x[i+1]
    const float* next = eta.ptr<float>(i + 1);
    float* ei = eta.ptr<float>(i);
    const float wi = w[i];
    const cv::v_float32x4 vw = cv::v_setall_f32(wi);
    int x = 0;
    for (; x <= width - 4; x += 4) {
      cv::v_store(ei + x, cv::v_muladd(vw, cv::v_load(next + x), cv::v_load(ei + x)));
    }
    for (; x < width; ++x) ei[x] += wi * next[x];
  }
}

// Transpose of a CV_32FC1 image. cv::transpose walks the destination by
// columns, one cache miss per element on large images; here 4 x 4 tiles are
// transposed in registers, and 16 source rows go together so that each
// destination row receives a whole 64-byte line at once.
cv::Mat TransposeFloat(const cv::Mat& src) {
  cv::Mat dst(src.cols, src.rows, CV_32FC1);
  constexpr int kBand = 16;
  int y0 = 0;
  for (; y0 + kBand <= src.rows; y0 += kBand) {
    int x = 0;
    for (; x + 4 <= src.cols; x += 4) {
      for (int s = 0; s < kBand; s += 4) {
        cv::v_float32x4 r0 = cv::v_load(src.ptr<float>(y0 + s) + x);
        cv::v_float32x4 r1 = cv::v_load(src.ptr<float>(y0 + s + 1) + x);
        cv::v_float32x4 r2 = cv::v_load(src.ptr<float>(y0 + s + 2) + x);
        cv::v_float32x4 r3 = cv::v_load(src.ptr<float>(y0 + s + 3) + x);
        cv::v_transpose4x4(r0, r1, r2, r3, r0, r1, r2, r3);
        cv::v_store(dst.ptr<float>(x) + y0 + s, r0);
        cv::v_store(dst.ptr<float>(x + 1) + y0 + s, r1);
        cv::v_store(dst.ptr<float>(x + 2) + y0 + s, r2);
        cv::v_store(dst.ptr<float>(x + 3) + y0 + s, r3);
      }
    }
    for (; x < src.cols; ++x) {
      for (int y = y0; y < y0 + kBand; ++y) dst.at<float>(x, y) = src.at<float>(y, x);
    }
  }
  for (int y = y0; y < src.rows; ++y) {  // the last rows, fewer than a band
    const float* row = src.ptr<float>(y);
    for (int x = 0; x < src.cols; ++x) dst.at<float>(x, y) = row[x];
  }
  return dst;
}

}  // namespace

cv::Mat WienerReflectance(const cv::Mat& grey, double zeta) {
  CV_Assert(grey.type() == CV_8UC1);
  // f = log V with V = 0 read as 1 (log 0 does not exist).
  std::array<float, 256> log_v{};
  for (int v = 0; v < 256; ++v) log_v[v] = static_cast<float>(std::log(v == 0 ? 1.0 : v));
  cv::Mat f(grey.size(), CV_32FC1);
  for (int y = 0; y < grey.rows; ++y) {
    const uint8_t* in = grey.ptr<uint8_t>(y);
    float* o = f.ptr<float>(y);
    for (int x = 0; x < grey.cols; ++x) o[x] = log_v[in[x]];
  }

  // Four image-sized buffers in all (f, its transpose, eta along rows, the
  // result), solved in place where possible: large temporaries are returned
  // to the OS between frames and cost page faults on the next one.
  cv::Mat eta_rows_transposed = TransposeFloat(f);
  SolveColumns(eta_rows_transposed, zeta, eta_rows_transposed);
  const cv::Mat eta_rows = TransposeFloat(eta_rows_transposed);
  eta_rows_transposed.release();
  cv::Mat reflectance;
  SolveColumns(f, zeta, reflectance);  // eta along columns, then overwritten
  const cv::Mat& eta_columns = reflectance;
  for (int y = 0; y < grey.rows; ++y) {
    const float* fy = f.ptr<float>(y);
    const float* ec = eta_columns.ptr<float>(y);
    const float* er = eta_rows.ptr<float>(y);
    float* o = reflectance.ptr<float>(y);
    const cv::v_float32x4 half = cv::v_setall_f32(0.5f);
    int x = 0;
    for (; x <= grey.cols - 4; x += 4) {
      const cv::v_float32x4 eta = (cv::v_load(ec + x) + cv::v_load(er + x)) * half;
      cv::v_store(o + x, cv::v_load(fy + x) - eta);
    }
    for (; x < grey.cols; ++x) o[x] = fy[x] - 0.5f * (ec[x] + er[x]);
  }
  return reflectance;
}

cv::Mat ApplyWiener(const cv::Mat& frame, const IlluminationOptions& options) {
  CV_Assert(frame.type() == CV_8UC3 || frame.type() == CV_8UC1);
  cv::Mat grey = frame;
  if (frame.channels() == 3) cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
  cv::Mat out = WienerReflectance(grey, options.wiener_zeta);
  StretchToUnitRange(out, 0.0f);
  return out;
}

}  // namespace topos::illumination_internal
