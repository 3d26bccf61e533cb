#include "core/place_thumbnail.h"

#include <algorithm>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/image_header.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace topos {
namespace {

// The imdecode flag that decodes `header` at the smallest DCT scale whose
// longer side is still at least kThumbnailMaxSide (PNG has no such scale:
// OpenCV decodes it whole whatever the flag).
int DecodeFlag(const ImageHeader& header) {
  const int64_t longer = std::max(header.width, header.height);
  if (header.format != ImageFormat::kJpeg) return cv::IMREAD_COLOR;
  if (longer >= 8 * kThumbnailMaxSide) return cv::IMREAD_REDUCED_COLOR_8;
  if (longer >= 4 * kThumbnailMaxSide) return cv::IMREAD_REDUCED_COLOR_4;
  if (longer >= 2 * kThumbnailMaxSide) return cv::IMREAD_REDUCED_COLOR_2;
  return cv::IMREAD_COLOR;
}

}  // namespace

absl::StatusOr<std::string> MakeThumbnailJpeg(std::string_view encoded) {
  absl::StatusOr<ImageHeader> header = ReadImageHeader(encoded);
  if (!header.ok()) return header.status();
  cv::Mat pixels;
  try {
    const cv::Mat buffer(1, static_cast<int>(encoded.size()), CV_8UC1,
                         const_cast<char*>(encoded.data()));
    pixels = cv::imdecode(buffer, DecodeFlag(*header));
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("the frame does not decode: ", e.what()));
  }
  if (pixels.empty()) return absl::InvalidArgumentError("the frame does not decode");

  const double scale =
      std::min(1.0, static_cast<double>(kThumbnailMaxSide) / std::max(pixels.cols, pixels.rows));
  cv::Mat small = pixels;
  if (scale < 1.0) {
    const cv::Size size(std::max(1, static_cast<int>(pixels.cols * scale + 0.5)),
                        std::max(1, static_cast<int>(pixels.rows * scale + 0.5)));
    cv::resize(pixels, small, size, 0, 0, cv::INTER_AREA);
  }
  std::vector<uchar> jpeg;
  for (int quality = 80; quality >= 20; quality -= 15) {
    if (!cv::imencode(".jpg", small, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality})) {
      return absl::InternalError("the thumbnail does not encode");
    }
    if (jpeg.size() <= static_cast<size_t>(kThumbnailMaxBytes)) {
      return std::string(jpeg.begin(), jpeg.end());
    }
  }
  return absl::InternalError(absl::StrCat("a ", small.cols, "x", small.rows, " thumbnail exceeds ",
                                          kThumbnailMaxBytes, " bytes at quality 20"));
}

}  // namespace topos
