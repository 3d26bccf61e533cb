#include "bench/lib/synthetic_descriptors.h"

#include <cmath>
#include <random>


namespace topos::bench {

v1::Descriptor SyntheticDescriptor(int place, int frame, uint64_t fingerprint, int length) {
  // Unsigned: the seed wraps modulo 2^32 (signed overflow at place 10^5 was UB).
  std::mt19937 rng(static_cast<uint32_t>(place) * 7919u + static_cast<uint32_t>(frame) * 104729u +
                   17u);
  std::uniform_real_distribution<float> noise(-0.02f, 0.02f);
  std::uniform_real_distribution<float> wild(0.2f, 8.0f);
  v1::Descriptor d;
  d.set_config_fingerprint(fingerprint);
  d.set_value_mean(0.5f);
  d.set_value_variance(0.05f);
  d.set_has_hue(true);
  for (int i = 0; i < length; ++i) {
    float v;
    if (place < 0) {
      v = wild(rng);
    } else {
      v = 2.0f + 1.5f * (1.0f + std::sin(0.37f * i * (place + 1) + place)) + noise(rng);
    }
    d.add_values(v);
  }
  return d;
}

}  // namespace topos::bench
