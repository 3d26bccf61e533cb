#include "core/image_header.h"

#include "absl/status/status.h"

namespace topos {
namespace {

uint32_t ReadBigEndian(std::string_view data, size_t offset, int bytes) {
  uint32_t value = 0;
  for (int i = 0; i < bytes; ++i) {
    value = (value << 8) | static_cast<uint8_t>(data[offset + i]);
  }
  return value;
}

constexpr std::string_view kPngSignature("\x89PNG\r\n\x1a\n", 8);
constexpr std::string_view kPngIend("\0\0\0\0IEND\xae\x42\x60\x82", 12);

bool IsStartOfFrame(uint8_t marker) {
  // SOF0..SOF15 except DHT (C4), JPG (C8) and DAC (CC).
  return marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
}

absl::StatusOr<ImageHeader> ReadJpegHeader(std::string_view data) {
  size_t pos = 2;  // after SOI
  while (true) {
    // Markers may be preceded by any number of 0xFF fill bytes.
    if (pos >= data.size() || static_cast<uint8_t>(data[pos]) != 0xFF) {
      return absl::InvalidArgumentError("JPEG has no frame header (SOF) before its data ends");
    }
    while (pos < data.size() && static_cast<uint8_t>(data[pos]) == 0xFF) ++pos;
    if (pos >= data.size()) return absl::InvalidArgumentError("JPEG is truncated inside a marker");
    const uint8_t marker = static_cast<uint8_t>(data[pos++]);
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no length
    if (marker == 0xD9 || marker == 0xDA) {
      return absl::InvalidArgumentError("JPEG has no frame header (SOF) before its scan");
    }
    if (pos + 2 > data.size()) {
      return absl::InvalidArgumentError("JPEG is truncated inside a segment");
    }
    const uint32_t length = ReadBigEndian(data, pos, 2);
    if (length < 2 || pos + length > data.size()) {
      return absl::InvalidArgumentError("JPEG segment length runs past the end of the data");
    }
    if (IsStartOfFrame(marker)) {
      if (length < 8) return absl::InvalidArgumentError("JPEG frame header is too short");
      ImageHeader header;
      header.format = ImageFormat::kJpeg;
      header.height = ReadBigEndian(data, pos + 3, 2);
      header.width = ReadBigEndian(data, pos + 5, 2);
      if (header.width == 0 || header.height == 0) {
        return absl::InvalidArgumentError("JPEG frame header has a zero dimension");
      }
      return header;
    }
    pos += length;
  }
}

absl::StatusOr<ImageHeader> ReadPngHeader(std::string_view data) {
  // Signature, IHDR length (13), "IHDR", width, height.
  if (data.size() < 8 + 8 + 13 || data.substr(12, 4) != "IHDR" || ReadBigEndian(data, 8, 4) != 13) {
    return absl::InvalidArgumentError("PNG does not start with an IHDR chunk");
  }
  ImageHeader header;
  header.format = ImageFormat::kPng;
  header.width = ReadBigEndian(data, 16, 4);
  header.height = ReadBigEndian(data, 20, 4);
  if (header.width == 0 || header.height == 0) {
    return absl::InvalidArgumentError("PNG header has a zero dimension");
  }
  return header;
}

}  // namespace

absl::StatusOr<ImageHeader> ReadImageHeader(std::string_view data) {
  if (data.empty()) return absl::InvalidArgumentError("image data is empty");
  if (data.size() >= 3 && static_cast<uint8_t>(data[0]) == 0xFF &&
      static_cast<uint8_t>(data[1]) == 0xD8 && static_cast<uint8_t>(data[2]) == 0xFF) {
    return ReadJpegHeader(data);
  }
  if (data.substr(0, kPngSignature.size()) == kPngSignature) return ReadPngHeader(data);
  return absl::InvalidArgumentError("image data is neither JPEG nor PNG");
}

bool HasImageTrailer(std::string_view data, ImageFormat format) {
  if (format == ImageFormat::kJpeg) {
    return data.size() >= 4 && static_cast<uint8_t>(data[data.size() - 2]) == 0xFF &&
           static_cast<uint8_t>(data[data.size() - 1]) == 0xD9;
  }
  return data.size() >= kPngIend.size() && data.substr(data.size() - kPngIend.size()) == kPngIend;
}

}  // namespace topos
