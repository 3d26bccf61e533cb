#include "server/image_decoder.h"

#include <limits>
#include <vector>

#include "absl/strings/str_cat.h"
#include "base/field_status.h"
#include "core/working_size.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace topos::server {
namespace {

// Both sides are positive. A PNG header's go up to 2^32 - 1, whose product
// overflows int64 (found by image_decoder_fuzzer: it wrapped negative and
// passed), so the product is never formed: w * h > m iff w > m / h.
absl::Status CheckPixels(int64_t width, int64_t height, int64_t max_pixels,
                         const std::string& field) {
  if (width > max_pixels / height) {
    return FieldError(absl::StatusCode::kResourceExhausted, field,
                      absl::StrCat("image of ", width, " x ", height,
                                   " pixels exceeds the limit of ", max_pixels, " pixels"));
  }
  return absl::OkStatus();
}

// ceil(a / n) for positive a: libjpeg's scaled output size
// (jpeg_calc_output_dimensions rounds up).
int64_t DivideRoundingUp(int64_t a, int n) { return (a + n - 1) / n; }

}  // namespace

int ReducedDecodeScale(int64_t width, int64_t height, const DecodeOptions& options) {
  if (options.working_width <= 0 || width <= 0 || height <= 0) return 1;
  // Past int, cv::Size cannot hold the frame (the pixel limit refuses it
  // anyway).
  if (width > std::numeric_limits<int>::max() || height > std::numeric_limits<int>::max()) {
    return 1;
  }
  const cv::Size working = WorkingSize(cv::Size(static_cast<int>(width), static_cast<int>(height)),
                                       options.working_width);
  for (const int n : {8, 4, 2}) {
    const cv::Size reduced(static_cast<int>(DivideRoundingUp(width, n)),
                           static_cast<int>(DivideRoundingUp(height, n)));
    // At least n times the working width, so the reduced frame loses no
    // resolution the descriptor uses (it is shrunk to the working width or
    // is exactly that), and the same working frame (ceil may round the
    // aspect ratio to another working height).
    if (width >= int64_t{n} * options.working_width &&
        WorkingSize(reduced, options.working_width) == working) {
      return n;
    }
  }
  return 1;
}

absl::StatusOr<ImageHeader> ParseImageHeader(std::string_view data, const std::string& field) {
  absl::StatusOr<ImageHeader> header = ReadImageHeader(data);
  if (!header.ok()) return InvalidField(field, std::string(header.status().message()));
  return header;
}

absl::StatusOr<cv::Mat> ImageDecoder::DecodeEncoded(const topos::v1::EncodedImage& image,
                                                    const std::string& field_prefix,
                                                    const DecodeOptions& options) const {
  const std::string data_field = field_prefix + ".data";
  const std::string_view data = image.data();
  absl::StatusOr<ImageHeader> header = ParseImageHeader(data, data_field);
  if (!header.ok()) return header.status();
  // A claimed size is optional (0 = take the header's); a stated one must
  // match, so a client that confused two frames' sizes hears of it.
  const bool width_differs = image.width() != 0 && image.width() != header->width;
  const bool height_differs = image.height() != 0 && image.height() != header->height;
  if (width_differs || height_differs) {
    return InvalidField(
        field_prefix + (width_differs ? ".width" : ".height"),
        absl::StrCat("claimed size ", image.width(), " x ", image.height(),
                     " does not match the file's ", header->width, " x ", header->height));
  }
  if (absl::Status s = CheckPixels(header->width, header->height, max_pixels_, data_field);
      !s.ok()) {
    return s;
  }
  const bool complete = HasImageTrailer(data, header->format);
  if (!complete) {
    return InvalidField(data_field, header->format == ImageFormat::kJpeg
                                        ? "JPEG is truncated (no end-of-image marker)"
                                        : "PNG is truncated (no IEND chunk)");
  }
  const int scale = header->format == ImageFormat::kJpeg
                        ? ReducedDecodeScale(header->width, header->height, options)
                        : 1;
  // IMREAD_REDUCED_GRAYSCALE_n sets the scale; with IMREAD_ANYCOLOR a colour
  // JPEG still decodes as BGR and a grey one as grey (OpenCV picks the
  // channels from IMREAD_COLOR / IMREAD_ANYCOLOR and the scale from the
  // REDUCED bits; tests/server/reduced_decode_test.cc checks both).
  int flags = cv::IMREAD_ANYCOLOR;
  if (scale == 2) flags |= cv::IMREAD_REDUCED_GRAYSCALE_2;
  if (scale == 4) flags |= cv::IMREAD_REDUCED_GRAYSCALE_4;
  if (scale == 8) flags |= cv::IMREAD_REDUCED_GRAYSCALE_8;
  cv::Mat decoded;
  try {
    const cv::Mat buffer(1, static_cast<int>(data.size()), CV_8UC1, const_cast<char*>(data.data()));
    decoded = cv::imdecode(buffer, flags);
  } catch (const cv::Exception& e) {
    return InvalidField(data_field, absl::StrCat("image does not decode: ", e.what()));
  }
  if (decoded.empty()) return InvalidField(data_field, "image does not decode");
  if (decoded.cols != DivideRoundingUp(header->width, scale) ||
      decoded.rows != DivideRoundingUp(header->height, scale)) {
    return InvalidField(data_field, "decoded image size differs from its header");
  }
  if (decoded.type() != CV_8UC3 && decoded.type() != CV_8UC1) {
    return InvalidField(data_field, "image is not 8-bit grey or colour");
  }
  return decoded;
}

absl::StatusOr<cv::Mat> ImageDecoder::DecodeRaw(const topos::v1::RawImage& image,
                                                const std::string& field_prefix) const {
  if (image.width() <= 0) return InvalidField(field_prefix + ".width", "must be positive");
  if (image.height() <= 0) return InvalidField(field_prefix + ".height", "must be positive");
  if (absl::Status s =
          CheckPixels(image.width(), image.height(), max_pixels_, field_prefix + ".data");
      !s.ok()) {
    return s;
  }
  int channels = 0;
  switch (image.pixel_format()) {
    case topos::v1::PIXEL_FORMAT_BGR8:
    case topos::v1::PIXEL_FORMAT_RGB8:
      channels = 3;
      break;
    case topos::v1::PIXEL_FORMAT_MONO8:
      channels = 1;
      break;
    default:
      return InvalidField(field_prefix + ".pixel_format",
                          "must be PIXEL_FORMAT_BGR8, PIXEL_FORMAT_RGB8 or PIXEL_FORMAT_MONO8");
  }
  const int64_t expected = int64_t{image.width()} * image.height() * channels;
  if (static_cast<int64_t>(image.data().size()) != expected) {
    return InvalidField(
        field_prefix + ".data",
        absl::StrCat("has ", image.data().size(), " bytes; ", image.width(), " x ", image.height(),
                     " x ", channels, " = ", expected, " expected"));
  }
  const cv::Mat view(image.height(), image.width(), channels == 3 ? CV_8UC3 : CV_8UC1,
                     const_cast<char*>(image.data().data()));
  cv::Mat pixels;
  if (image.pixel_format() == topos::v1::PIXEL_FORMAT_RGB8) {
    cv::cvtColor(view, pixels, cv::COLOR_RGB2BGR);
  } else {
    pixels = view.clone();
  }
  return pixels;
}

}  // namespace topos::server
