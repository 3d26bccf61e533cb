// GCC 12 reports false -W(maybe-)uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises its products with -march=native; the warning is not about
// this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/bubble_cell_means.h"

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "Eigen/Dense"
#include "core/frame_features.h"
#include "opencv2/core.hpp"

namespace topos {

namespace {

// Eight doubles: one AVX-512 register, two AVX ones, four SSE ones.
using Lanes = Eigen::Array<double, 8, 1>;
constexpr int kLanes = 8;

// The kernel rows s + a (a = 0..s; row s - a is the same) of every filter,
// cut into chunks of kLanes taps and zero-padded past 2s + 1:
// chunk (a * chunks + c) * kBubbleFilterCount + f holds k_f(s + a, 8c .. 8c + 7).
std::vector<Lanes> KernelRowChunks(const FilterBank& bank, int chunks) {
  const int s = bank.half_size();
  std::vector<Lanes> out(static_cast<size_t>((s + 1) * chunks * kBubbleFilterCount), Lanes::Zero());
  for (int a = 0; a <= s; ++a) {
    for (int c = 0; c < chunks; ++c) {
      for (int f = 0; f < kBubbleFilterCount; ++f) {
        Lanes& chunk = out[static_cast<size_t>((a * chunks + c) * kBubbleFilterCount + f)];
        for (int i = 0; i < kLanes; ++i) {
          const int tap = c * kLanes + i;
          if (tap <= 2 * s) chunk(i) = bank.filters()[f].kernel.at<double>(s + a, tap);
        }
      }
    }
  }
  return out;
}

// Row `y` of the padded image (BORDER_REFLECT_101 on all sides) into `out`
// (width + 2s floats), from the rows of `grey`.
void PaddedRow(const cv::Mat& grey, int y, int s, const std::vector<int>& left,
               const std::vector<int>& right, float* out) {
  const float* src = grey.ptr<float>(cv::borderInterpolate(y - s, grey.rows, cv::BORDER_REFLECT_101));
  for (int x = 0; x < s; ++x) out[x] = src[left[x]];
  std::memcpy(out + s, src, sizeof(float) * grey.cols);
  for (int x = 0; x < s; ++x) out[s + grey.cols + x] = src[right[x]];
}

// next[x] = previous[x] + sum(row[0..x)) for x in 0..n (next[0] = 0): one
// row of the integral image from the one above, `prefix` (n doubles) being
// scratch. A single running sum is bound by the latency of one addition per
// pixel, so the row is cut into four quarters summed side by side from
// zero; each quarter then gets the total of the ones before it, together
// with the row above, in a vectorised pass.
void IntegralRow(const float* row, int n, const double* previous, double* next, double* prefix) {
  const int quarter = n / 4;
  double r0 = 0.0, r1 = 0.0, r2 = 0.0, r3 = 0.0;
  for (int i = 0; i < quarter; ++i) {
    r0 += row[i];
    r1 += row[quarter + i];
    r2 += row[2 * quarter + i];
    r3 += row[3 * quarter + i];
    prefix[i] = r0;
    prefix[quarter + i] = r1;
    prefix[2 * quarter + i] = r2;
    prefix[3 * quarter + i] = r3;
  }
  for (int x = 4 * quarter; x < n; ++x) {
    r3 += row[x];
    prefix[x] = r3;
  }
  const double offsets[4] = {0.0, r0, r0 + r1, r0 + r1 + r2};
  next[0] = 0.0;
  for (int k = 0; k < 4; ++k) {
    const int begin = k * quarter;
    const int length = k == 3 ? n - begin : quarter;
    Eigen::Map<Eigen::ArrayXd>(next + 1 + begin, length) =
        Eigen::Map<const Eigen::ArrayXd>(previous + 1 + begin, length) +
        (Eigen::Map<const Eigen::ArrayXd>(prefix + begin, length) + offsets[k]);
  }
}

}  // namespace

std::vector<Eigen::MatrixXd> FilterCellMeans(const cv::Mat& grey, const FilterBank& bank,
                                             const PanTiltTable& table) {
  CV_Assert(grey.type() == CV_32FC1 && grey.cols == table.width && grey.rows == table.height);
  const int s = bank.half_size();
  const int n_filters = static_cast<int>(bank.filters().size());
  const int n_pan = table.pan_bins();
  const int n_tilt = table.tilt_bins();
  const int padded_width = grey.cols + 2 * s;
  const int padded_height = grey.rows + 2 * s;
  const int columns = padded_width + 1;  // S(y, x) = sum of padded[<y][<x], x = 0..padded_width
  const int window = 2 * s + 1;          // integral rows a row boundary needs

  CV_Assert(n_filters == kBubbleFilterCount);
  // A corner's window is 2s + 1 columns, read in `chunks` loads of kLanes;
  // the last load runs up to `overrun` columns past the window, so every
  // integral row carries that many spare (zero) columns.
  const int chunks = (2 * s + kLanes) / kLanes;
  const int overrun = chunks * kLanes - (2 * s + 1);
  const int stride = columns + overrun;

  // Per-thread scratch, reused from frame to frame.
  thread_local std::vector<int> left, right;
  thread_local std::vector<float> padded_row;
  thread_local std::vector<double> prefix;
  thread_local std::vector<double> ring;  // S(y) in row y % window, `stride` apart
  left.resize(s);
  right.resize(s);
  for (int x = 0; x < s; ++x) {
    left[x] = cv::borderInterpolate(x - s, grey.cols, cv::BORDER_REFLECT_101);
    right[x] = cv::borderInterpolate(grey.cols + x, grey.cols, cv::BORDER_REFLECT_101);
  }
  padded_row.resize(padded_width);
  prefix.resize(padded_width);
  ring.assign(static_cast<size_t>(window) * stride, 0.0);
  const auto integral_row = [&](int y) { return ring.data() + static_cast<size_t>(y % window) * stride; };

  const std::vector<Lanes> kernel = KernelRowChunks(bank, chunks);
  Eigen::MatrixXd corners(n_tilt + 1,
                          (n_pan + 1) * n_filters);  // G(t, p) of f at (t, f * (n_pan + 1) + p)

  // For row boundary t and column boundary p (centre row c = R_t + s,
  // centre column cc = C_p + s of the padded frame),
  //   G(t, p) = sum_{a,b in -s..s} k(s + a, s + b) S(c + a, cc + b)
  //           = sum_{a = 0..s} sum_{j = 0..2s} k(s + a, j) (S(c + a) + S(c - a))(cc - s + j)
  // (kernel rows are even, so rows c + a and c - a share a kernel row; for
  // a = 0 the row is taken once): the kernel rows dotted with windows of the
  // integral rows, all five filters at once, kLanes taps per step.
  static_assert(kBubbleFilterCount == 5, "the corner loop keeps one accumulator per filter");
  thread_local std::vector<const double*> up, down;
  up.resize(s + 1);
  down.resize(s + 1);
  const auto corners_of_boundary = [&](int t) {
    const int centre_row = table.tilt_begin[t] + s;
    for (int a = 0; a <= s; ++a) {
      up[a] = integral_row(centre_row + a);
      down[a] = integral_row(centre_row - a);
    }
    // Two corners at a time: each kernel chunk loaded once feeds ten
    // independent accumulators (one chain per filter would wait on the
    // latency of its multiply-adds).
    for (int p = 0; p <= n_pan; p += 2) {
      const bool pair = p + 1 <= n_pan;
      const int begin0 = table.pan_begin[p];  // cc - s
      const int begin1 = pair ? table.pan_begin[p + 1] : begin0;
      Lanes a00 = Lanes::Zero(), a01 = Lanes::Zero(), a02 = Lanes::Zero(), a03 = Lanes::Zero(),
            a04 = Lanes::Zero();
      Lanes a10 = Lanes::Zero(), a11 = Lanes::Zero(), a12 = Lanes::Zero(), a13 = Lanes::Zero(),
            a14 = Lanes::Zero();
      const Lanes* k = kernel.data();
      for (int a = 0; a <= s; ++a) {
        const double* u0 = up[a] + begin0;
        const double* u1 = up[a] + begin1;
        const double* d0 = down[a] + begin0;
        const double* d1 = down[a] + begin1;
        for (int c = 0; c < chunks; ++c, k += kBubbleFilterCount) {
          Lanes x0 = Eigen::Map<const Lanes>(u0 + c * kLanes);
          Lanes x1 = Eigen::Map<const Lanes>(u1 + c * kLanes);
          if (a > 0) {
            x0 += Eigen::Map<const Lanes>(d0 + c * kLanes);
            x1 += Eigen::Map<const Lanes>(d1 + c * kLanes);
          }
          a00 += k[0] * x0;
          a10 += k[0] * x1;
          a01 += k[1] * x0;
          a11 += k[1] * x1;
          a02 += k[2] * x0;
          a12 += k[2] * x1;
          a03 += k[3] * x0;
          a13 += k[3] * x1;
          a04 += k[4] * x0;
          a14 += k[4] * x1;
        }
      }
      const double g0[kBubbleFilterCount] = {a00.sum(), a01.sum(), a02.sum(), a03.sum(), a04.sum()};
      const double g1[kBubbleFilterCount] = {a10.sum(), a11.sum(), a12.sum(), a13.sum(), a14.sum()};
      for (int f = 0; f < kBubbleFilterCount; ++f) {
        corners(t, f * (n_pan + 1) + p) = g0[f];
        if (pair) corners(t, f * (n_pan + 1) + p + 1) = g1[f];
      }
    }
  };

  // Stream the integral image row by row through a ring of `window` rows
  // instead of padding the whole frame and integrating it (two full-frame
  // images, the integral one in double, 12 bytes a pixel written and read
  // back several times): boundary t is handled as soon as its last row,
  // R_t + 2s, exists, while rows R_t .. R_t + 2s are all in the ring.
  int t = 0;
  for (int y = 0;; ++y) {
    while (t <= n_tilt && table.tilt_begin[t] + 2 * s == y) corners_of_boundary(t++);
    if (y == padded_height) break;
    PaddedRow(grey, y, s, left, right, padded_row.data());
    IntegralRow(padded_row.data(), padded_width, integral_row(y), integral_row(y + 1),
                prefix.data());
  }
  CV_Assert(t == n_tilt + 1);

  std::vector<Eigen::MatrixXd> means(n_filters, Eigen::MatrixXd(n_pan, n_tilt));
  for (int f = 0; f < n_filters; ++f) {
    const SpatialFilter& filter = bank.filters()[f];
    auto g = [&](int t, int p) { return corners(t, f * (n_pan + 1) + p); };
    for (int t = 0; t < n_tilt; ++t) {
      const int rows = table.tilt_begin[t + 1] - table.tilt_begin[t];
      for (int p = 0; p < n_pan; ++p) {
        const int cols = table.pan_begin[p + 1] - table.pan_begin[p];
        const double sum = g(t + 1, p + 1) - g(t, p + 1) - g(t + 1, p) + g(t, p);
        means[f](p, t) = filter.Normalize(sum / (static_cast<double>(rows) * cols));
      }
    }
  }
  return means;
}

}  // namespace topos
