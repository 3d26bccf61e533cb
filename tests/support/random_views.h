// Pseudo-random 64-value place views for PlaceMemory's band-rule and
// evidence-check tests: views of unrelated keys correlate near 0, and
// MixWithNoise sets how much of a view a query keeps.
//
// Pure functions; thread-safe.
#ifndef TOPOS_TESTS_SUPPORT_RANDOM_VIEWS_H_
#define TOPOS_TESTS_SUPPORT_RANDOM_VIEWS_H_

#include <cstdint>
#include <vector>

#include "core/place_memory.h"

namespace topos::testing {

inline constexpr int kRandomViewLength = 64;

// A pseudo-random view in [1, 2) per key (SplitMix64 of key and index).
std::vector<float> RandomView(uint64_t key);

// alpha a + (1 - alpha) RandomView(noise_key): ρ with a ≈ alpha / sqrt(alpha² + (1 - alpha)²).
std::vector<float> MixWithNoise(const std::vector<float>& a, uint64_t noise_key, float alpha);

// A detected place of `frames` (ids first_id, first_id + 1, ...), one subplace of all of them.
DetectedPlace PlaceOfFrames(const std::vector<std::vector<float>>& frames, uint64_t first_id);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_RANDOM_VIEWS_H_
