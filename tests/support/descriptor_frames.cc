#include "tests/support/descriptor_frames.h"

#include "core/frame_features.h"

namespace topos::testing {

v1::Frame ConstantDescriptorFrame(uint64_t sequence, uint64_t fingerprint, float level) {
  v1::Frame frame;
  frame.set_sequence_number(sequence);
  v1::Descriptor* d = frame.mutable_precomputed_descriptor();
  for (int i = 0; i < kExtendedDescriptorLength; ++i) d->add_values(level + 0.001f * (i % 7));
  d->set_config_fingerprint(fingerprint);
  d->set_value_mean(0.5f);
  d->set_value_variance(0.05f);
  d->set_has_hue(true);
  return frame;
}

}  // namespace topos::testing
