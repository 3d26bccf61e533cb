// Synthetic precomputed descriptors for server tests and benchmarks: streams
// with exactly known places, without decoding or describing images.
#ifndef TOPOS_BENCH_LIB_SYNTHETIC_DESCRIPTORS_H_
#define TOPOS_BENCH_LIB_SYNTHETIC_DESCRIPTORS_H_

#include <cstdint>

#include "core/frame_features.h"
#include "topos/v1/descriptor.pb.h"

namespace topos::bench {

// A descriptor of `length` values (default: the map defaults' bubbles plus
// gradient block; kBubbleDescriptorLength for a thesis map): frames of the
// same `place` (>= 0) are near-identical (coherent), frames of different
// places or transitions
// (place < 0) are far apart (incoherent). Deterministic in (place, frame);
// tagged with `fingerprint` so a map with that fingerprint accepts it.
v1::Descriptor SyntheticDescriptor(int place, int frame, uint64_t fingerprint,
                                   int length = kExtendedDescriptorLength);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_SYNTHETIC_DESCRIPTORS_H_
