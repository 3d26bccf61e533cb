// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/shifted_correlation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "Eigen/Core"

namespace topos {
namespace {

// Pearson correlation of x[0, n) and y[0, n), in double.
double Correlation(const float* x, const float* y, size_t n) {
  double sx = 0.0, sy = 0.0;
  for (size_t i = 0; i < n; ++i) {
    sx += x[i];
    sy += y[i];
  }
  const double mx = sx / static_cast<double>(n);
  const double my = sy / static_cast<double>(n);
  double sxy = 0.0, sxx = 0.0, syy = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double dx = x[i] - mx;
    const double dy = y[i] - my;
    sxy += dx * dy;
    sxx += dx * dx;
    syy += dy * dy;
  }
  if (sxx <= 0.0 || syy <= 0.0) return 0.0;
  return sxy / std::sqrt(sxx * syy);
}

void CheckFits(size_t a_size, size_t b_size, int column_length, int max_shift) {
  const size_t n = a_size;
  const size_t length = column_length > 0 ? static_cast<size_t>(column_length) : 0;
  if (b_size != n || length == 0 || n % length != 0 || max_shift < 0 ||
      static_cast<size_t>(max_shift) >= n / length) {
    std::fprintf(
        stderr,
        "ShiftedCorrelation: lengths %zu / %zu, column_length %d, max_shift %d do not fit\n",
        a_size, b_size, column_length, max_shift);
    std::abort();
  }
}

// Row r of the result: views[r][begin, begin + count), mean removed and
// scaled to unit norm (all zeros when constant), so a dot product of two
// such rows is the Pearson correlation of the two ranges.
Eigen::MatrixXd Standardised(const std::vector<std::span<const float>>& views, size_t begin,
                             size_t count) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(views.size()), static_cast<Eigen::Index>(count));
  for (size_t r = 0; r < views.size(); ++r) {
    const float* x = views[r].data() + begin;
    double sum = 0.0;
    for (size_t i = 0; i < count; ++i) sum += x[i];
    const double mean = sum / static_cast<double>(count);
    double squares = 0.0;
    for (size_t i = 0; i < count; ++i) {
      const double d = x[i] - mean;
      out(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(i)) = d;
      squares += d * d;
    }
    if (squares > 0.0) {
      out.row(static_cast<Eigen::Index>(r)) /= std::sqrt(squares);
    } else {
      out.row(static_cast<Eigen::Index>(r)).setZero();
    }
  }
  return out;
}

}  // namespace

std::vector<double> ShiftedCorrelationMatrix(const std::vector<std::span<const float>>& a,
                                             const std::vector<std::span<const float>>& b,
                                             int column_length, int max_shift) {
  if (a.empty() || b.empty()) return {};
  const size_t n = a.front().size();
  for (const auto& x : a) CheckFits(x.size(), n, column_length, max_shift);
  for (const auto& y : b) CheckFits(y.size(), n, column_length, max_shift);
  Eigen::MatrixXd best = Standardised(a, 0, n) * Standardised(b, 0, n).transpose();
  for (int s = 1; s <= max_shift; ++s) {
    const size_t offset = static_cast<size_t>(s) * static_cast<size_t>(column_length);
    const size_t overlap = n - offset;
    // a shifted against b: a[offset, n) with b[0, overlap), and back.
    best =
        best.cwiseMax(Standardised(a, offset, overlap) * Standardised(b, 0, overlap).transpose());
    best =
        best.cwiseMax(Standardised(a, 0, overlap) * Standardised(b, offset, overlap).transpose());
  }
  std::vector<double> out(a.size() * b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    for (size_t j = 0; j < b.size(); ++j) {
      out[i * b.size() + j] = best(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
    }
  }
  return out;
}

double ShiftedCorrelation(std::span<const float> a, std::span<const float> b, int column_length,
                          int max_shift) {
  const size_t n = a.size();
  CheckFits(a.size(), b.size(), column_length, max_shift);
  const size_t length = static_cast<size_t>(column_length);
  double best = Correlation(a.data(), b.data(), n);
  for (int s = 1; s <= max_shift; ++s) {
    const size_t offset = static_cast<size_t>(s) * length;
    const size_t overlap = n - offset;
    best = std::max(best, Correlation(a.data() + offset, b.data(), overlap));
    best = std::max(best, Correlation(a.data(), b.data() + offset, overlap));
  }
  return best;
}

}  // namespace topos
