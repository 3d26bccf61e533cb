#include "core/chi_square.h"

#include <cstdio>
#include <cstdlib>

namespace topos {

double ChiSquareDistance(std::span<const float> x, std::span<const float> y, double epsilon) {
  if (x.size() != y.size()) {
    std::fprintf(stderr, "ChiSquareDistance: lengths %zu and %zu differ\n", x.size(), y.size());
    std::abort();
  }
  double sum = 0.0;
  for (size_t k = 0; k < x.size(); ++k) {
    const double a = x[k];
    const double b = y[k];
    const double d = a - b;
    sum += d * d / (a + b + epsilon);
  }
  return sum;
}

}  // namespace topos
