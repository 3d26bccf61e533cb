#include "tests/support/hand_made_places.h"

#include <cmath>

#include "core/shifted_correlation.h"
#include "gtest/gtest.h"

namespace topos::testing {

std::vector<float> Pattern(int k) {
  std::vector<float> v(kViewLength);
  for (int i = 0; i < kViewLength; ++i) v[i] = 2.0f + std::sin(i * (k + 1) * 0.9f + k * 1.3f);
  return v;
}

std::vector<float> Mix(const std::vector<float>& a, const std::vector<float>& b, float alpha) {
  std::vector<float> q(kViewLength);
  for (int i = 0; i < kViewLength; ++i) q[i] = b[i] + alpha * (a[i] - b[i]);
  return q;
}

double Rho(const std::vector<float>& a, const std::vector<float>& b) {
  return ShiftedCorrelation(a, b, kViewLength, 0);
}

DetectedPlace Place(const std::vector<float>& view, uint64_t first_id) {
  DetectedPlace p;
  Subplace s;
  for (int f = 0; f < 3; ++f) {
    p.frame_ids.push_back(first_id + f);
    p.descriptors.push_back(view);
    s.members.push_back(f);
  }
  p.mean = view;
  s.mean = view;
  p.subplaces.push_back(s);
  return p;
}

PlaceMemory ThreePlaces(const PlaceMemoryOptions& options) {
  PlaceMemory m = *PlaceMemory::Create(options);
  EXPECT_TRUE(m.Learn(Place(Pattern(0), 100), "r").ok());
  EXPECT_TRUE(m.Learn(Place(Pattern(1), 200), "r").ok());
  EXPECT_TRUE(m.Learn(Place(Pattern(2), 300), "r", {.previous_place_id = 1}).ok());
  return m;
}

}  // namespace topos::testing
