// Reading the format and dimensions of a JPEG or PNG file from its first
// bytes (JPEG SOF, PNG IHDR), without decoding it — to check a size claim or
// a pixel limit before anything is allocated, or to label a frame cheaply.
//
// Pure functions; thread-safe.
#ifndef TOPOS_CORE_IMAGE_HEADER_H_
#define TOPOS_CORE_IMAGE_HEADER_H_

#include <cstdint>
#include <string_view>

#include "absl/status/statusor.h"

namespace topos {

enum class ImageFormat { kJpeg, kPng };

struct ImageHeader {
  ImageFormat format = ImageFormat::kJpeg;
  int64_t width = 0;
  int64_t height = 0;
};

// INVALID_ARGUMENT, saying what is wrong, for anything but a JPEG or PNG
// whose header is complete and has non-zero dimensions.
absl::StatusOr<ImageHeader> ReadImageHeader(std::string_view data);

// True when the file ends as a complete one of `format` does (JPEG: EOI
// marker, PNG: IEND chunk). libjpeg decodes a truncated file into a partly
// grey image without an error, so decoding alone does not prove this.
bool HasImageTrailer(std::string_view data, ImageFormat format);

}  // namespace topos

#endif  // TOPOS_CORE_IMAGE_HEADER_H_
