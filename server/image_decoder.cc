#include "server/image_decoder.h"

#include <vector>

#include "absl/strings/str_cat.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "server/field_status.h"

namespace topos::server {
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

absl::StatusOr<ImageHeader> ParseJpegHeader(std::string_view data, const std::string& field) {
  size_t pos = 2;  // after SOI
  while (true) {
    // Markers may be preceded by any number of 0xFF fill bytes.
    if (pos >= data.size() || static_cast<uint8_t>(data[pos]) != 0xFF) {
      return InvalidField(field, "JPEG has no frame header (SOF) before its data ends");
    }
    while (pos < data.size() && static_cast<uint8_t>(data[pos]) == 0xFF) ++pos;
    if (pos >= data.size()) return InvalidField(field, "JPEG is truncated inside a marker");
    const uint8_t marker = static_cast<uint8_t>(data[pos++]);
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no length
    if (marker == 0xD9 || marker == 0xDA) {
      return InvalidField(field, "JPEG has no frame header (SOF) before its scan");
    }
    if (pos + 2 > data.size()) return InvalidField(field, "JPEG is truncated inside a segment");
    const uint32_t length = ReadBigEndian(data, pos, 2);
    if (length < 2 || pos + length > data.size()) {
      return InvalidField(field, "JPEG segment length runs past the end of the data");
    }
    if (IsStartOfFrame(marker)) {
      if (length < 8) return InvalidField(field, "JPEG frame header is too short");
      ImageHeader header;
      header.format = ImageFormat::kJpeg;
      header.height = ReadBigEndian(data, pos + 3, 2);
      header.width = ReadBigEndian(data, pos + 5, 2);
      if (header.width == 0 || header.height == 0) {
        return InvalidField(field, "JPEG frame header has a zero dimension");
      }
      return header;
    }
    pos += length;
  }
}

absl::StatusOr<ImageHeader> ParsePngHeader(std::string_view data, const std::string& field) {
  // Signature, IHDR length (13), "IHDR", width, height.
  if (data.size() < 8 + 8 + 13 || data.substr(12, 4) != "IHDR" || ReadBigEndian(data, 8, 4) != 13) {
    return InvalidField(field, "PNG does not start with an IHDR chunk");
  }
  ImageHeader header;
  header.format = ImageFormat::kPng;
  header.width = ReadBigEndian(data, 16, 4);
  header.height = ReadBigEndian(data, 20, 4);
  if (header.width == 0 || header.height == 0) {
    return InvalidField(field, "PNG header has a zero dimension");
  }
  return header;
}

absl::Status CheckPixels(int64_t width, int64_t height, int64_t max_pixels,
                         const std::string& field) {
  if (width * height > max_pixels) {
    return FieldError(absl::StatusCode::kResourceExhausted, field,
                      absl::StrCat("image of ", width, " x ", height,
                                   " pixels exceeds the limit of ", max_pixels, " pixels"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ImageHeader> ParseImageHeader(std::string_view data, const std::string& field) {
  if (data.empty()) return InvalidField(field, "image data is empty");
  if (data.size() >= 3 && static_cast<uint8_t>(data[0]) == 0xFF &&
      static_cast<uint8_t>(data[1]) == 0xD8 && static_cast<uint8_t>(data[2]) == 0xFF) {
    return ParseJpegHeader(data, field);
  }
  if (data.substr(0, kPngSignature.size()) == kPngSignature) return ParsePngHeader(data, field);
  return InvalidField(field, "image data is neither JPEG nor PNG");
}

absl::StatusOr<cv::Mat> ImageDecoder::DecodeEncoded(const topos::v1::EncodedImage& image,
                                                    const std::string& field_prefix) const {
  const std::string data_field = field_prefix + ".data";
  const std::string_view data = image.data();
  absl::StatusOr<ImageHeader> header = ParseImageHeader(data, data_field);
  if (!header.ok()) return header.status();
  if (image.width() != header->width || image.height() != header->height) {
    return InvalidField(
        field_prefix + ".width",
        absl::StrCat("claimed size ", image.width(), " x ", image.height(),
                     " does not match the file's ", header->width, " x ", header->height));
  }
  if (absl::Status s = CheckPixels(header->width, header->height, max_pixels_, data_field);
      !s.ok()) {
    return s;
  }
  const bool complete =
      header->format == ImageFormat::kJpeg
          ? (data.size() >= 4 && static_cast<uint8_t>(data[data.size() - 2]) == 0xFF &&
             static_cast<uint8_t>(data[data.size() - 1]) == 0xD9)
          : (data.size() >= kPngIend.size() &&
             data.substr(data.size() - kPngIend.size()) == kPngIend);
  if (!complete) {
    return InvalidField(data_field, header->format == ImageFormat::kJpeg
                                        ? "JPEG is truncated (no end-of-image marker)"
                                        : "PNG is truncated (no IEND chunk)");
  }
  cv::Mat decoded;
  try {
    const cv::Mat buffer(1, static_cast<int>(data.size()), CV_8UC1, const_cast<char*>(data.data()));
    decoded = cv::imdecode(buffer, cv::IMREAD_ANYCOLOR);
  } catch (const cv::Exception& e) {
    return InvalidField(data_field, absl::StrCat("image does not decode: ", e.what()));
  }
  if (decoded.empty()) return InvalidField(data_field, "image does not decode");
  if (decoded.cols != header->width || decoded.rows != header->height) {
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
