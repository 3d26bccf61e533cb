// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises its products with -march=native; the warning is not about
// this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "core/bubble_invariants.h"

#include <cmath>

#include "Eigen/Dense"

namespace topos {

void ComputeBubbleInvariants(const HarmonicBasis& basis, const Eigen::MatrixXd& cell_values,
                             float* out) {
  // rho = value + RHO_0, times the original's factor 4.
  const Eigen::MatrixXd rho4 = 4.0 * (cell_values.array() + 1.0).matrix();
  // Contract pan first (10 x n_tilt), then tilt (10 x 10).
  const Eigen::MatrixXd pan_cos_rho = basis.pan_cos * rho4;
  const Eigen::MatrixXd pan_sin_rho = basis.pan_sin * rho4;
  const Eigen::MatrixXd a = pan_cos_rho * basis.tilt_cos;
  const Eigen::MatrixXd b = pan_sin_rho * basis.tilt_cos;
  const Eigen::MatrixXd c = pan_cos_rho * basis.tilt_sin;
  const Eigen::MatrixXd d = pan_sin_rho * basis.tilt_sin;
  for (int h1 = 0; h1 < kPanTiltHarmonics; ++h1) {
    for (int h2 = 0; h2 < kPanTiltHarmonics; ++h2) {
      const double energy = a(h1, h2) * a(h1, h2) + b(h1, h2) * b(h1, h2) + c(h1, h2) * c(h1, h2) +
                            d(h1, h2) * d(h1, h2);
      out[kPanTiltHarmonics * h1 + h2] = static_cast<float>(std::log1p(energy));
    }
  }
}

}  // namespace topos
