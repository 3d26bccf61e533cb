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

// Solves every column of `f` (CV_32FC1): returns eta with
// (zeta I + D^T D) eta_col = zeta f_col.
cv::Mat SolveColumns(const cv::Mat& f, double zeta) {
  const int n = f.rows;
  const int width = f.cols;
  const std::vector<float> w = ThomasPivotInverses(n, zeta);
  const float z = static_cast<float>(zeta);
  cv::Mat eta(f.size(), CV_32FC1);
  {  // forward sweep
    const float* f0 = f.ptr<float>(0);
    float* e0 = eta.ptr<float>(0);
    for (int x = 0; x < width; ++x) e0[x] = z * f0[x] * w[0];
  }
  for (int i = 1; i < n; ++i) {
    const float* fi = f.ptr<float>(i);
    const float* prev = eta.ptr<float>(i - 1);
    float* ei = eta.ptr<float>(i);
    const float wi = w[i];
    for (int x = 0; x < width; ++x) ei[x] = (z * fi[x] + prev[x]) * wi;
  }
  for (int i = n - 2; i >= 0; --i) {  // backward sweep
    const float* next = eta.ptr<float>(i + 1);
    float* ei = eta.ptr<float>(i);
    const float wi = w[i];
    for (int x = 0; x < width; ++x) ei[x] += wi * next[x];
  }
  return eta;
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

  const cv::Mat eta_columns = SolveColumns(f, zeta);
  cv::Mat f_transposed;
  cv::transpose(f, f_transposed);
  cv::Mat eta_rows;
  cv::transpose(SolveColumns(f_transposed, zeta), eta_rows);

  cv::Mat reflectance(grey.size(), CV_32FC1);
  for (int y = 0; y < grey.rows; ++y) {
    const float* fy = f.ptr<float>(y);
    const float* ec = eta_columns.ptr<float>(y);
    const float* er = eta_rows.ptr<float>(y);
    float* o = reflectance.ptr<float>(y);
    for (int x = 0; x < grey.cols; ++x) o[x] = fy[x] - 0.5f * (ec[x] + er[x]);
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
