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

  cv::Mat padded;
  cv::copyMakeBorder(grey, padded, s, s, s, s, cv::BORDER_REFLECT_101);
  cv::Mat integral;  // (H + 2s + 1) x (W + 2s + 1), S(y, x) = sum of padded[<y][<x]
  cv::integral(padded, integral, CV_64F);
  const int integral_cols = integral.cols;

  const Eigen::MatrixXd weights = FoldedWeights(bank);
  const int folded = (s + 1) * (s + 1);

  // corners[f](t, p) = G(t, p) for t in 0..n_tilt, p in 0..n_pan.
  std::vector<Eigen::MatrixXd> corners(n_filters, Eigen::MatrixXd(n_tilt + 1, n_pan + 1));
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_fold(s + 1,
                                                                                 integral_cols);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> gathered(n_pan + 1,
                                                                                 folded);
  Eigen::MatrixXd corner_row(n_pan + 1, n_filters);
  for (int t = 0; t <= n_tilt; ++t) {
    const int centre_row = table.tilt_begin[t] + s;
    // Fold rows centre +- a of the integral image.
    for (int a = 0; a <= s; ++a) {
      const double* below = integral.ptr<double>(centre_row + a);
      double* out = row_fold.row(a).data();
      if (a == 0) {
        for (int x = 0; x < integral_cols; ++x) out[x] = below[x];
      } else {
        const double* above = integral.ptr<double>(centre_row - a);
        for (int x = 0; x < integral_cols; ++x) out[x] = below[x] + above[x];
      }
    }
    // Fold columns centre +- b at every column boundary.
    for (int p = 0; p <= n_pan; ++p) {
      const int centre_col = table.pan_begin[p] + s;
      double* out = gathered.row(p).data();
      for (int a = 0; a <= s; ++a) {
        const double* row = row_fold.row(a).data();
        double* dst = out + (s + 1) * a;
        dst[0] = row[centre_col];
        for (int b = 1; b <= s; ++b) dst[b] = row[centre_col + b] + row[centre_col - b];
      }
    }
    corner_row.noalias() = gathered * weights;
    for (int f = 0; f < n_filters; ++f) corners[f].row(t) = corner_row.col(f).transpose();
  }

  std::vector<Eigen::MatrixXd> means(n_filters, Eigen::MatrixXd(n_pan, n_tilt));
  for (int f = 0; f < n_filters; ++f) {
    const SpatialFilter& filter = bank.filters()[f];
    const Eigen::MatrixXd& g = corners[f];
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

Eigen::MatrixXd ChannelCellMeans(const cv::Mat& channel, const PanTiltTable& table,
                                 double divisor) {
  const int n_pan = table.pan_bins();
  const int n_tilt = table.tilt_bins();
  Eigen::MatrixXd means = Eigen::MatrixXd::Zero(n_pan, n_tilt);
  for (int t = 0; t < n_tilt; ++t) {
    for (int i = table.tilt_begin[t]; i < table.tilt_begin[t + 1]; ++i) {
      const uint8_t* row = channel.ptr<uint8_t>(i);
      for (int p = 0; p < n_pan; ++p) {
        uint32_t sum = 0;  // 255 x segment length: fits for any width below 2^24
        for (int j = table.pan_begin[p]; j < table.pan_begin[p + 1]; ++j) sum += row[j];
        means(p, t) += sum;
      }
    }
    const int rows = table.tilt_begin[t + 1] - table.tilt_begin[t];
    for (int p = 0; p < n_pan; ++p) {
      const int cols = table.pan_begin[p + 1] - table.pan_begin[p];
      means(p, t) /= static_cast<double>(rows) * cols * divisor;
    }
  }
  return means;
}

}  // namespace topos
