#include "tests/support/random_views.h"

namespace topos::testing {
namespace {

uint64_t SplitMix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace

std::vector<float> RandomView(uint64_t key) {
  std::vector<float> v(kRandomViewLength);
  for (int i = 0; i < kRandomViewLength; ++i) {
    v[i] = 1.0f + static_cast<float>(SplitMix(key * 1000003 + i) >> 40) / 16777216.0f;
  }
  return v;
}

std::vector<float> MixWithNoise(const std::vector<float>& a, uint64_t noise_key, float alpha) {
  const std::vector<float> n = RandomView(noise_key);
  std::vector<float> q(kRandomViewLength);
  for (int i = 0; i < kRandomViewLength; ++i) q[i] = alpha * a[i] + (1.0f - alpha) * n[i];
  return q;
}

DetectedPlace PlaceOfFrames(const std::vector<std::vector<float>>& frames, uint64_t first_id) {
  DetectedPlace d;
  Subplace s;
  d.mean.assign(kRandomViewLength, 0.0f);
  for (size_t f = 0; f < frames.size(); ++f) {
    d.frame_ids.push_back(first_id + f);
    d.descriptors.push_back(frames[f]);
    s.members.push_back(static_cast<int>(f));
    for (int i = 0; i < kRandomViewLength; ++i) {
      d.mean[i] += frames[f][i] / static_cast<float>(frames.size());
    }
  }
  s.mean = d.mean;
  d.subplaces.push_back(s);
  return d;
}

}  // namespace topos::testing
