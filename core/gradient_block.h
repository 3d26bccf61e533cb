// GradientBlock: a spatially resolved gradient-orientation block appended to
// the bubble descriptor (a Topos extension; not in the thesis).
//
// Why: the bubble descriptor is rotation invariant in pan by construction
// (its 10 x 10 harmonics keep only magnitudes), so it cannot say *where* in
// the view a structure is. On GardensPoint day -> night that leaves frame
// retrieval near chance (EVALUATION.md), while a coarse map of gradient
// orientations, normalised block by block, survives the change of light:
// local contrast normalisation removes the gain and offset a lamp or the
// sun puts on a region, and orientations do not depend on either.
//
// What: the illuminated frame (the output of core/illumination.h, so the
// block is illumination-compensated like the bubbles) in grey -- the
// descriptor passes the grey plane it computes anyway, so only one channel
// is resized -- resized with INTER_AREA to 128 x 64 (the whole field of
// view, any aspect ratio), quantised to 8 bits, and described by a histogram of oriented
// gradients (cv::HOGDescriptor): 16 x 16-pixel cells, 9 unsigned
// orientation bins, 2 x 2-cell blocks with a stride of one cell (7 x 3
// blocks), each block L2-Hys normalised (clipped at 0.2, renormalised).
// 7 * 3 * 4 * 9 = 756 values in [0, 1], finite and >= 0 like the bubbles.
//
// The sizes were chosen on a retrieval proxy (EVALUATION.md, "How the
// gradient block was found"): 16-pixel cells on a 128-pixel width
// retrieved as well as 8-pixel cells (R@1 0.64 vs 0.63 on GardensPoint day -> night, cosine, no
// illumination method) at a fifth of the length (756 vs 3780 values).
//
// Thread-safety: immutable after construction; Compute() is const and may
// run on many threads at once.
#ifndef TOPOS_CORE_GRADIENT_BLOCK_H_
#define TOPOS_CORE_GRADIENT_BLOCK_H_

#include <span>

#include "absl/status/status.h"
#include "opencv2/core.hpp"
#include "opencv2/objdetect.hpp"

namespace topos {

class GradientBlock {
 public:
  static constexpr int kWidth = 128;
  static constexpr int kHeight = 64;
  static constexpr int kCellSize = 16;
  static constexpr int kBins = 9;
  // (128/16 - 1) * (64/16 - 1) blocks of 2 x 2 cells x 9 bins.
  static constexpr int kLength = (kWidth / kCellSize - 1) * (kHeight / kCellSize - 1) * 4 * kBins;

  GradientBlock();

  // illuminated: CV_32FC3 (BGR) or CV_32FC1 in [0, 1], at least 1 x 1.
  // out: kLength values. INVALID_ARGUMENT for another type or size of out;
  // INTERNAL if OpenCV fails.
  absl::Status Compute(const cv::Mat& illuminated, std::span<float> out) const;

 private:
  cv::HOGDescriptor hog_;
};

}  // namespace topos

#endif  // TOPOS_CORE_GRADIENT_BLOCK_H_
