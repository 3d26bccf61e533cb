// A camera frame's bytes, as the server takes them apart: the JPEG/PNG
// header (core/image_header.h), the trailer check, then the server's decode
// path (server/image_decoder.h) with the size claimed from the header, as an
// honest client would (or none, when it does not fit an int32); and the same bytes as a RawImage whose first 5 bytes
// give width, height and pixel format.
//
// Invariants beyond "no crash": a decoded image has the header's size and
// 8-bit grey or colour pixels; a raw image keeps its size.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "core/image_header.h"
#include "server/image_decoder.h"

namespace {

// 1 Mpixel keeps each decode short; the limit check itself is what matters.
constexpr int64_t kMaxPixels = 1 << 20;

void Check(bool condition) {
  if (!condition) std::abort();
}

void DecodeEncoded(std::string_view bytes) {
  static const topos::server::ImageDecoder decoder(kMaxPixels);
  absl::StatusOr<topos::ImageHeader> header = topos::ReadImageHeader(bytes);
  topos::HasImageTrailer(bytes, topos::ImageFormat::kJpeg);
  topos::HasImageTrailer(bytes, topos::ImageFormat::kPng);
  topos::v1::EncodedImage image;
  image.set_data(bytes.data(), bytes.size());
  if (header.ok()) {
    Check(header->width > 0 && header->height > 0);
    // A size that fits the proto's int32 is claimed; a larger one is left
    // 0 ("take the header's"), as a client may, so the limit sees it.
    if (header->width <= INT32_MAX && header->height <= INT32_MAX) {
      image.set_width(static_cast<int32_t>(header->width));
      image.set_height(static_cast<int32_t>(header->height));
    }
  }
  absl::StatusOr<cv::Mat> decoded = decoder.DecodeEncoded(image, "frame.encoded_image");
  if (!decoded.ok()) return;
  Check(header.ok());
  Check(decoded->cols == header->width && decoded->rows == header->height);
  Check(decoded->type() == CV_8UC3 || decoded->type() == CV_8UC1);
}

void DecodeRaw(std::string_view bytes) {
  static const topos::server::ImageDecoder decoder(kMaxPixels);
  if (bytes.size() < 5) return;
  const auto* u = reinterpret_cast<const uint8_t*>(bytes.data());
  topos::v1::RawImage image;
  // Signed, so negative and zero sizes are tried too.
  image.set_width(static_cast<int16_t>(u[0] | u[1] << 8));
  image.set_height(static_cast<int16_t>(u[2] | u[3] << 8));
  image.set_pixel_format(static_cast<topos::v1::PixelFormat>(u[4] % 5));
  image.set_data(bytes.data() + 5, bytes.size() - 5);
  absl::StatusOr<cv::Mat> decoded = decoder.DecodeRaw(image, "frame.raw_image");
  if (!decoded.ok()) return;
  Check(decoded->cols == image.width() && decoded->rows == image.height());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  DecodeEncoded(bytes);
  DecodeRaw(bytes);
  return 0;
}
