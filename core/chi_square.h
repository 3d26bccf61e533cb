// χ² distance between two non-negative descriptor blocks, the coherency
// measure of place detection (thesis eq. 1.2):
//
//   χ²(x, y) = Σ_k (x_k − y_k)² / (x_k + y_k + ε)
//
// The original had no ε, so two values both near 0 could produce 0/0 or a
// huge ratio from rounding noise; ε > 0 bounds every term by (x−y)²/ε and
// makes χ²(0, 0) = 0. Inputs must be finite and >= 0 (the place detector
// validates them); with ε > 0 the result is then finite and >= 0.
//
// Thread-safety: a pure function.
#ifndef TOPOS_CORE_CHI_SQUARE_H_
#define TOPOS_CORE_CHI_SQUARE_H_

#include <span>

namespace topos {

// Default ε of the χ² denominator.
inline constexpr double kDefaultChiSquareEpsilon = 1e-6;

// χ²(x, y) over equal-length spans (CHECK-fails on a length mismatch, a
// programming error).
double ChiSquareDistance(std::span<const float> x, std::span<const float> y,
                         double epsilon = kDefaultChiSquareEpsilon);

}  // namespace topos

#endif  // TOPOS_CORE_CHI_SQUARE_H_
