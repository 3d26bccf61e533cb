// BubbleDescriptor: the holistic bubble descriptor of one camera frame
// (thesis appendix A, as the original ROS code computes it), the default
// DescriptorExtractor.
//
// Compute(frame) runs, in order:
//   1. Working size (core/working_size.h). A frame wider than `working_width` is first resized
//      with INTER_AREA to that width (height in proportion; core/area_resize.h,
//      cv::resize's result made faster). A 4000 x 3000
//      photo therefore costs about as much as a 640 x 480 frame, and the
//      descriptor depends on the field of view, not on the sensor's pixels.
//   2. Illumination (core/illumination.h) on the working-size frame; the
//      steps below read only its grey and its 8-bit colour
//      (IlluminatedPlanes), which ApplyIlluminationPlanes makes without the
//      full-resolution float colour image.
//   3. Six bubbles over the pan/tilt cells of the working-size frame
//      (core/pan_tilt_table.h), with the focal length scaled to its width:
//      f = focal_length_px * width / reference_width. So GardensPoint's
//      960 x 540 day frames (resized to 640 x 360) and 640 x 360 night frames
//      get the same cells.
//        - five filter bubbles: per-cell means of the normalised responses of
//          the filter bank (core/filter_bank.h) to the grey illuminated image
//          (0.299 R + 0.587 G + 0.114 B, or the single channel);
//        - one hue bubble: per-cell means of a gated hue code / 255 (below).
//   4. The 10 x 10 pan-rotation invariants of each bubble
//      (core/bubble_invariants.h): descriptor values 0..499 are the filter
//      bubbles in bank order, 500..599 the hue bubble, each block indexed
//      10 * h_pan + h_tilt.
//   5. With `gradient_block`, values 600..1355 are the gradient-orientation
//      block of the grey illuminated frame (core/gradient_block.h). The length is
//      600 without it, 1356 with it, whatever the other options.
//
// Hue code, from the 8-bit HSV (H 0..179, S and V 0..255) of the image the
// hue is taken from, as the original's gating loop intended (that loop
// edited local copies it never wrote back, so it changed nothing):
//   V < val_lower               -> 0 (too dark to have a colour)
//   else S < sat_lower          -> 1 if V < 128, 254 if V < val_upper, else 255
//   else (chromatic)            -> H + 38 (38..217, clear of the grey codes)
// For the colour methods (none, histogram equalisation, gamma DCT, adaptive
// gamma) the hue comes from the illuminated image. The single-channel
// methods (camera model, Wiener) have no colour of their own, so
// `single_channel_hue` decides: kFrameHue (default) takes the hue of the
// working-size camera frame before illumination, i.e. the hue block is then
// NOT illumination-compensated; kNone writes zeros and sets
// FrameFeatures::has_hue = false so the hue coherency test is skipped.
//
// Informativeness statistics (thesis eq. 1.1): mean and population variance,
// over the cells, of the cell means of V / 255 of the working-size camera
// frame *before* illumination. Illumination methods stretch the contrast of a
// black or lens-capped frame into noise; judged after them, a frame with no
// information would look informative.
//
// Thread-safety: immutable after Create; Compute() is const and may run on
// many threads at once (the pan/tilt table cache is internally locked).
// Each calling thread keeps its own scratch buffers (about 12 MB for a
// 640 x 480 working frame) alive between calls: allocating them afresh per
// frame cost more in page faults than the arithmetic on them.
#ifndef TOPOS_CORE_BUBBLE_DESCRIPTOR_H_
#define TOPOS_CORE_BUBBLE_DESCRIPTOR_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/descriptor_extractor.h"
#include "core/filter_bank.h"
#include "core/frame_features.h"
#include "core/gradient_block.h"
#include "core/illumination.h"
#include "core/pan_tilt_table.h"
#include "opencv2/core.hpp"

namespace topos {

// Where the hue block of a single-channel illumination method comes from.
enum class SingleChannelHue {
  kFrameHue = 0,  // the camera frame's own hue, uncompensated
  kNone = 1,      // no hue: zeros, FrameFeatures::has_hue = false
};

struct BubbleDescriptorOptions {
  IlluminationOptions illumination;

  // Camera geometry: the focal length in pixels for a frame `reference_width`
  // pixels wide (the original's 466 px at 640 x 480).
  double focal_length_px = 466.0;
  int reference_width = 640;

  // Frames wider than this are resized to it first (16..8192). The filter
  // size scales with it: 29 x 29 at 640 (FilterSizeForWorkingWidth).
  int working_width = 640;

  // Hue gating thresholds on the 8-bit V and S (0..255; the launch files'
  // values). val_lower <= val_upper.
  int val_lower = 10;
  int val_upper = 255;
  int sat_lower = 10;

  SingleChannelHue single_channel_hue = SingleChannelHue::kFrameHue;

  // Append the gradient-orientation block (a Topos extension; off = the
  // thesis's descriptor). The map defaults (core/pipeline_options.h) turn it
  // on: it is what makes recognition survive day -> night.
  bool gradient_block = false;

  // Values Compute() writes: 600, or 1356 with the gradient block.
  int descriptor_length() const {
    return gradient_block ? kExtendedDescriptorLength : kBubbleDescriptorLength;
  }

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

class BubbleDescriptor final : public DescriptorExtractor {
 public:
  // Validates `options` and builds the filter bank.
  static absl::StatusOr<std::unique_ptr<BubbleDescriptor>> Create(
      const BubbleDescriptorOptions& options);

  std::string name() const override { return "bubble"; }
  int length() const override { return options_.descriptor_length(); }
  // FNV-1a 64 over an algorithm version, every option (illumination
  // included), the working geometry and every filter coefficient.
  uint64_t fingerprint() const override { return fingerprint_; }

  // frame: CV_8UC3 BGR or CV_8UC1 grey, at least 1 x 1.
  absl::Status Compute(const cv::Mat& frame, FrameFeatures* out) const override;

  // The steps of Compute, exposed for benchmarks and the reference tests.
  //
  // Step 1: validates `frame` and returns it at working size (the frame
  // itself, not a copy, when it is not wider than working_width).
  absl::StatusOr<cv::Mat> ToWorkingSize(const cv::Mat& frame) const;
  // Steps 3-5: `illuminated` is ApplyIllumination's output for
  // `working_frame` (CV_32FC3 or CV_32FC1 in [0, 1], same size).
  absl::Status ComputeFromIlluminated(const cv::Mat& illuminated, const cv::Mat& working_frame,
                                      FrameFeatures* out) const;

  // The focal length used for a working frame `width` pixels wide.
  double FocalLengthForWidth(int width) const;

  const BubbleDescriptorOptions& options() const { return options_; }
  const FilterBank& filter_bank() const { return filter_bank_; }

 private:
  BubbleDescriptor(const BubbleDescriptorOptions& options, FilterBank filter_bank);

  // Steps 3-5 from the illuminated planes of `working_frame`, unchecked.
  absl::Status ComputeChecked(const IlluminatedPlanes& planes, const cv::Mat& working_frame,
                              FrameFeatures* out) const;

  const BubbleDescriptorOptions options_;
  const FilterBank filter_bank_;
  const uint64_t fingerprint_;
  const GradientBlock gradient_block_;
  PanTiltTableCache tables_;
};

// The gated hue code of one 8-bit HSV pixel (see above).
uint8_t GatedHueCode(uint8_t hue, uint8_t saturation, uint8_t value,
                     const BubbleDescriptorOptions& options);

}  // namespace topos

#endif  // TOPOS_CORE_BUBBLE_DESCRIPTOR_H_
