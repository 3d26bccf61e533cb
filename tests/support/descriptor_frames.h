// Frames that carry a precomputed descriptor instead of pixels, for tests of
// the client library and the stream path that need frames the server takes
// quickly but whose content does not matter.
//
// Thread-safety: plain functions.
#ifndef TOPOS_TESTS_SUPPORT_DESCRIPTOR_FRAMES_H_
#define TOPOS_TESTS_SUPPORT_DESCRIPTOR_FRAMES_H_

#include <cstdint>

#include "topos/v1/navigate.pb.h"

namespace topos::testing {

// Frame `sequence` whose descriptor is the map default's length (bubbles plus
// gradient block), every value near `level`, stamped with the map's
// descriptor `fingerprint` (Map.descriptor_fingerprint) and a well-lit
// colour frame's statistics, so the server accepts it. Every such frame
// looks like the last: a stream of them is one place.
v1::Frame ConstantDescriptorFrame(uint64_t sequence, uint64_t fingerprint, float level = 1.0f);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_DESCRIPTOR_FRAMES_H_
