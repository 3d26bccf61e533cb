// PipelineOptions: the settings of one map's perception and cognition —
// descriptor, place detector, place memory — as one value, and the two
// presets every tool and the server share:
//
//   * DefaultPipelineOptions(): the map defaults, tuned on the shared data
//     (EVALUATION.md); each value's reason is written next to it in the .cc.
//   * ThesisPipelineOptions(): the thesis's method as published (the bubble
//     descriptor alone, the Freiburg adaptive-gamma launch thresholds,
//     τ_r = 1.8 of Table 2.3), kept selectable so every table can show it.
//
// The three parts must agree (the detector expects the descriptor's length,
// the memory the detector's place view); Validate() says which does not.
//
// A plain value; thread-compatible.
#ifndef TOPOS_CORE_PIPELINE_OPTIONS_H_
#define TOPOS_CORE_PIPELINE_OPTIONS_H_

#include "absl/status/status.h"
#include "core/bubble_descriptor.h"
#include "core/place_detector.h"
#include "core/place_memory.h"

namespace topos {

struct PipelineOptions {
  BubbleDescriptorOptions descriptor;
  PlaceDetectorOptions detector;
  PlaceMemoryOptions memory;

  // Sets the lengths that follow from `descriptor` (the detector's
  // descriptor_length, its place view, the memory's descriptor_length): the
  // gradient block when the descriptor has one, else the whole bubble
  // descriptor. Call after changing descriptor.gradient_block.
  void DeriveLengths();

  // Each part's Validate(), then their agreement. INVALID_ARGUMENT naming
  // the field otherwise.
  absl::Status Validate() const;
};

PipelineOptions DefaultPipelineOptions();
PipelineOptions ThesisPipelineOptions();

}  // namespace topos

#endif  // TOPOS_CORE_PIPELINE_OPTIONS_H_
