// Hand-made place views for PlaceMemory's recognition-rule tests
// (place_memory_decisions_test, place_memory_path_rule_test): 12-value
// descriptors (4 columns of 3) whose correlations a test can compute
// itself. With the SVMs at γ = 1000 a query frame that is not a learned
// frame gets no vote (η = 0), so every score g is exactly the correlation of
// the means, which Rho() gives.
//
// Pure functions; thread-safe.
#ifndef TOPOS_TESTS_SUPPORT_HAND_MADE_PLACES_H_
#define TOPOS_TESTS_SUPPORT_HAND_MADE_PLACES_H_

#include <cstdint>
#include <vector>

#include "core/place_memory.h"

namespace topos::testing {

inline constexpr int kViewLength = 12;

// View k: low mutual correlations (|ρ| < 0.25 between k = 0, 1, 2).
std::vector<float> Pattern(int k);

// b + alpha (a - b): alpha of the way from b to a.
std::vector<float> Mix(const std::vector<float>& a, const std::vector<float>& b, float alpha);

// The unshifted correlation of two views.
double Rho(const std::vector<float>& a, const std::vector<float>& b);

// Three frames of one view (ids first_id, +1, +2), one subplace.
DetectedPlace Place(const std::vector<float>& view, uint64_t first_id);

// P = Pattern(0) (id 1), A = Pattern(1) (id 2), B = Pattern(2) (id 3,
// learned right after P, so linked with it), all by robot "r". Learning
// failures are test failures (EXPECT).
PlaceMemory ThreePlaces(const PlaceMemoryOptions& options);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_HAND_MADE_PLACES_H_
