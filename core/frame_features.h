// FrameFeatures: what perception hands to cognition for one camera frame.
//
// A plain value type; copy it freely. Not synchronised: share a const
// instance between threads, or give each thread its own.
#ifndef TOPOS_CORE_FRAME_FEATURES_H_
#define TOPOS_CORE_FRAME_FEATURES_H_

#include <vector>

#include "absl/status/status.h"

namespace topos {

// Layout of the bubble descriptor (thesis appendix A, H1 = H2 = 9): six
// bubbles of 10 x 10 pan/tilt harmonics, five spatial-filter bubbles first,
// then the hue bubble. Inside a block, index = 10 * h_pan + h_tilt.
inline constexpr int kBubbleHarmonics = 10;
inline constexpr int kBubbleBlockLength = kBubbleHarmonics * kBubbleHarmonics;
inline constexpr int kBubbleFilterCount = 5;
inline constexpr int kIntensityBlockBegin = 0;
inline constexpr int kIntensityBlockLength = kBubbleFilterCount * kBubbleBlockLength;  // 500
inline constexpr int kHueBlockBegin = kIntensityBlockLength;                           // 500
inline constexpr int kHueBlockLength = kBubbleBlockLength;                             // 100
inline constexpr int kBubbleDescriptorLength = kIntensityBlockLength + kHueBlockLength;  // 600
// With BubbleDescriptorOptions::gradient_block (core/gradient_block.h), the
// 756 gradient-orientation values follow the bubbles.
inline constexpr int kGradientBlockBegin = kBubbleDescriptorLength;  // 600
inline constexpr int kGradientBlockLength = 756;
inline constexpr int kExtendedDescriptorLength = kGradientBlockBegin + kGradientBlockLength;  // 1356

struct FrameFeatures {
  // The holistic descriptor: kBubbleDescriptorLength values for the bubble
  // descriptor, kExtendedDescriptorLength with its gradient block. Every
  // value is finite and >= 0.
  std::vector<float> descriptor;
  // Informativeness statistics (thesis eq. 1.1): mean and population
  // variance of the frame's value channel V / 255, over the bubble cells.
  float value_mean = 0.0f;
  float value_variance = 0.0f;
  // False when the descriptor has no hue block (its hue values are then all
  // zero and the hue coherency test must be skipped).
  bool has_hue = true;
};

// The largest descriptor value cognition accepts. Descriptors of [0, 1]
// images stay far below it (at most 20.1 over the GardensPoint frames), and
// it keeps every squared distance of kExtendedDescriptorLength values finite
// in float: a finite 1e20, say, made a distance infinite and the SLINK
// insert abort (RELIABILITY.md §12.1).
inline constexpr float kMaxDescriptorValue = 1e6f;

// Whether `v` may be a descriptor value: finite and in [0, kMaxDescriptorValue].
inline bool IsDescriptorValue(float v) { return v >= 0.0f && v <= kMaxDescriptorValue; }

// The checks every frame's features must pass before cognition uses them
// (PlaceDetector rule 1; the server applies them to precomputed descriptors
// too): `descriptor_length` values, each IsDescriptorValue, and a finite
// value_mean and value_variance. INVALID_ARGUMENT otherwise, whose message
// names the first offending field and whose field path
// (base/field_status.h) is "descriptor", "value_mean" or "value_variance".
absl::Status ValidateFrameFeatures(const FrameFeatures& features, int descriptor_length);

}  // namespace topos

#endif  // TOPOS_CORE_FRAME_FEATURES_H_
