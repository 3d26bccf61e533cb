#include "core/gradient_block.h"

#include <algorithm>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/area_resize.h"
#include "core/frame_features.h"
#include "opencv2/imgproc.hpp"

namespace topos {

// The descriptor layout reserves exactly this block's length.
static_assert(GradientBlock::kLength == kGradientBlockLength);

GradientBlock::GradientBlock()
    : hog_(cv::Size(kWidth, kHeight), cv::Size(2 * kCellSize, 2 * kCellSize),
           cv::Size(kCellSize, kCellSize), cv::Size(kCellSize, kCellSize), kBins) {}

absl::Status GradientBlock::Compute(const cv::Mat& illuminated, std::span<float> out) const {
  if (illuminated.empty() ||
      (illuminated.type() != CV_32FC3 && illuminated.type() != CV_32FC1)) {
    return absl::InvalidArgumentError(
        "gradient block: the illuminated image must be a non-empty CV_32FC3 or CV_32FC1");
  }
  if (static_cast<int>(out.size()) != kLength) {
    return absl::InvalidArgumentError(
        absl::StrCat("gradient block: output has ", out.size(), " values, needs ", kLength));
  }
  thread_local cv::Mat small, grey, thumbnail8;
  thread_local std::vector<float> values;
  try {
    // Resize first, then grey: both are linear, so the order does not change
    // the result (up to float rounding), and the conversion then runs on
    // 128 x 64 pixels instead of the whole frame.
    ResizeArea(illuminated, cv::Size(kWidth, kHeight), small);
    const cv::Mat* thumbnail = &small;
    if (small.channels() == 3) {
      cv::cvtColor(small, grey, cv::COLOR_BGR2GRAY);
      thumbnail = &grey;
    }
    thumbnail->convertTo(thumbnail8, CV_8U, 255.0);
    hog_.compute(thumbnail8, values);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("gradient block: OpenCV failed: ", e.what()));
  }
  if (static_cast<int>(values.size()) != kLength) {
    return absl::InternalError(
        absl::StrCat("gradient block: HOG gave ", values.size(), " values, expected ", kLength));
  }
  // HOG values are >= 0; the clamp guards the layout's promise against
  // rounding.
  std::transform(values.begin(), values.end(), out.begin(),
                 [](float v) { return std::max(v, 0.0f); });
  return absl::OkStatus();
}

}  // namespace topos
