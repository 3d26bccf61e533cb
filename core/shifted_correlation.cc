#include "core/shifted_correlation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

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

}  // namespace

double ShiftedCorrelation(std::span<const float> a, std::span<const float> b, int column_length,
                          int max_shift) {
  const size_t n = a.size();
  const size_t length = column_length > 0 ? static_cast<size_t>(column_length) : 0;
  if (b.size() != n || length == 0 || n % length != 0 || max_shift < 0 ||
      static_cast<size_t>(max_shift) >= n / length) {
    std::fprintf(stderr,
                 "ShiftedCorrelation: lengths %zu / %zu, column_length %d, max_shift %d do not fit\n",
                 a.size(), b.size(), column_length, max_shift);
    std::abort();
  }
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
