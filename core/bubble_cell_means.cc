// GCC 12 reports false -W(maybe-)uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises its products with -march=native; the warning is not about
// this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/bubble_cell_means.h"

#include <cstdint>

#include "Eigen/Dense"
#include "opencv2/imgproc.hpp"

namespace topos {

namespace {

// The quadrant weights of every filter: row (s + 1) * a + b holds
// k(s + a, s + b) for a, b in 0..s, one column per filter.
Eigen::MatrixXd FoldedWeights(const FilterBank& bank) {
  const int s = bank.half_size();
  const int folded = (s + 1) * (s + 1);
  Eigen::MatrixXd weights(folded, static_cast<Eigen::Index>(bank.filters().size()));
  for (size_t f = 0; f < bank.filters().size(); ++f) {
    const cv::Mat& kernel = bank.filters()[f].kernel;
    for (int a = 0; a <= s; ++a) {
      for (int b = 0; b <= s; ++b) {
        weights((s + 1) * a + b, static_cast<Eigen::Index>(f)) = kernel.at<double>(s + a, s + b);
      }
    }
  }
  return weights;
}

}  // namespace

std::vector<Eigen::MatrixXd> FilterCellMeans(const cv::Mat& grey, const FilterBank& bank,
                                             const PanTiltTable& table) {
  const int s = bank.half_size();
  const int n_filters = static_cast<int>(bank.filters().size());
  const int n_pan = table.pan_bins();
  const int n_tilt = table.tilt_bins();

  // Per-thread scratch, reused from frame to frame: fresh multi-megabyte
  // buffers cost more in page faults than the arithmetic on them.
  thread_local cv::Mat padded;
  thread_local cv::Mat integral;  // (H + 2s + 1) x (W + 2s + 1): S(y, x) = sum padded[<y][<x]
  cv::copyMakeBorder(grey, padded, s, s, s, s, cv::BORDER_REFLECT_101);
  cv::integral(padded, integral, CV_64F);
  const int integral_cols = integral.cols;

  const Eigen::MatrixXd weights = FoldedWeights(bank);
  const int folded = (s + 1) * (s + 1);

  // For each row boundary t, row p of `gathered` holds the folded
  // integral-image samples around corner (t, p); one small product then
  // gives G(t, p) for every filter.
  using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using ConstRow = Eigen::Map<const Eigen::RowVectorXd>;
  thread_local RowMajorMatrix row_fold;
  thread_local RowMajorMatrix gathered;
  row_fold.resize(s + 1, integral_cols);
  gathered.resize(n_pan + 1, folded);
  Eigen::MatrixXd corners(n_tilt + 1,
                          (n_pan + 1) * n_filters);  // G(t, p) of f at (t, f * (n_pan + 1) + p)
  Eigen::MatrixXd corner_row(n_pan + 1, n_filters);
  for (int t = 0; t <= n_tilt; ++t) {
    const int centre_row = table.tilt_begin[t] + s;
    // Fold rows centre +- a of the integral image.
    row_fold.row(0) = ConstRow(integral.ptr<double>(centre_row), integral_cols);
    for (int a = 1; a <= s; ++a) {
      row_fold.row(a) = ConstRow(integral.ptr<double>(centre_row + a), integral_cols) +
                        ConstRow(integral.ptr<double>(centre_row - a), integral_cols);
    }
    // Fold columns centre +- b at every column boundary.
    for (int p = 0; p <= n_pan; ++p) {
      const int centre_col = table.pan_begin[p] + s;
      double* out = gathered.row(p).data();
      for (int a = 0; a <= s; ++a) {
        const double* row = row_fold.row(a).data();
        Eigen::Map<Eigen::RowVectorXd> dst(out + (s + 1) * a, s + 1);
        dst(0) = row[centre_col];
        dst.tail(s) =
            ConstRow(row + centre_col + 1, s) + ConstRow(row + centre_col - s, s).reverse();
      }
    }
    corner_row.noalias() = gathered * weights;
    for (int f = 0; f < n_filters; ++f) {
      corners.row(t).segment(f * (n_pan + 1), n_pan + 1) = corner_row.col(f).transpose();
    }
  }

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
