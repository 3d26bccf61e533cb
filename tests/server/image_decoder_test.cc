#include "server/image_decoder.h"

#include <string>
#include <vector>

#include "base/field_status.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"

namespace topos::server {
namespace {

std::string Encode(const cv::Mat& image, const std::string& extension) {
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(extension, image, bytes));
  return std::string(bytes.begin(), bytes.end());
}

cv::Mat Gradient(int width, int height) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(x % 256, y % 256, (x + y) % 256);
    }
  }
  return image;
}

topos::v1::EncodedImage Encoded(const std::string& data, int width, int height) {
  topos::v1::EncodedImage image;
  image.set_data(data);
  image.set_width(width);
  image.set_height(height);
  return image;
}

// A PNG signature and IHDR claiming `width` x `height`, nothing else.
std::string PngHeaderClaiming(uint32_t width, uint32_t height) {
  std::string png("\x89PNG\r\n\x1a\n", 8);
  png += std::string("\0\0\0\x0d", 4) + "IHDR";
  for (uint32_t v : {width, height}) {
    for (int shift = 24; shift >= 0; shift -= 8)
      png.push_back(static_cast<char>((v >> shift) & 0xFF));
  }
  png += std::string("\x08\x02\0\0\0", 5) + std::string(4, '\0');  // depth, colour, crc
  png += std::string("\0\0\0\0IEND\xae\x42\x60\x82", 12);
  return png;
}

TEST(ImageHeaderTest, ReadsJpegAndPngDimensions) {
  const cv::Mat image = Gradient(37, 21);
  auto jpeg = ParseImageHeader(Encode(image, ".jpg"), "f");
  ASSERT_TRUE(jpeg.ok()) << jpeg.status();
  EXPECT_EQ(jpeg->format, ImageFormat::kJpeg);
  EXPECT_EQ(jpeg->width, 37);
  EXPECT_EQ(jpeg->height, 21);
  auto png = ParseImageHeader(Encode(image, ".png"), "f");
  ASSERT_TRUE(png.ok()) << png.status();
  EXPECT_EQ(png->format, ImageFormat::kPng);
  EXPECT_EQ(png->width, 37);
  EXPECT_EQ(png->height, 21);
}

TEST(ImageHeaderTest, RejectsGarbageAndEmpty) {
  for (const std::string& data : {std::string(), std::string("hello world"),
                                  std::string("\xff\xd8\xff", 3), std::string("\x89PNG", 4)}) {
    auto header = ParseImageHeader(data, "frame.encoded_image.data");
    ASSERT_FALSE(header.ok());
    EXPECT_EQ(header.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(FieldOf(header.status()), "frame.encoded_image.data");
  }
}

TEST(ImageDecoderTest, DecodesJpegPngAndGrey) {
  ImageDecoder decoder(1 << 20);
  const cv::Mat image = Gradient(64, 48);
  for (const char* ext : {".jpg", ".png"}) {
    auto decoded =
        decoder.DecodeEncoded(Encoded(Encode(image, ext), 64, 48), "frame.encoded_image");
    ASSERT_TRUE(decoded.ok()) << ext << " " << decoded.status();
    EXPECT_EQ(decoded->type(), CV_8UC3);
    EXPECT_EQ(decoded->cols, 64);
  }
  cv::Mat grey;
  cv::extractChannel(image, grey, 0);
  auto decoded = decoder.DecodeEncoded(Encoded(Encode(grey, ".png"), 64, 48), "f");
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(decoded->type(), CV_8UC1);
}

TEST(ImageDecoderTest, RejectsTruncatedFiles) {
  ImageDecoder decoder(1 << 20);
  const cv::Mat image = Gradient(64, 48);
  for (const char* ext : {".jpg", ".png"}) {
    const std::string full = Encode(image, ext);
    for (size_t keep : {full.size() / 2, full.size() - 1}) {
      auto decoded = decoder.DecodeEncoded(Encoded(full.substr(0, keep), 64, 48), "fe");
      ASSERT_FALSE(decoded.ok()) << ext << " kept " << keep;
      EXPECT_EQ(decoded.status().code(), absl::StatusCode::kInvalidArgument);
      EXPECT_EQ(FieldOf(decoded.status()), "fe.data");
    }
  }
}

TEST(ImageDecoderTest, HugeClaimIsRefusedBeforeDecoding) {
  ImageDecoder decoder(16 << 20);
  auto decoded =
      decoder.DecodeEncoded(Encoded(PngHeaderClaiming(100000, 100000), 100000, 100000), "fe");
  ASSERT_FALSE(decoded.ok());
  EXPECT_EQ(decoded.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(decoded.status().message().find("100000 x 100000"), std::string::npos);
}

TEST(ImageDecoderTest, ClaimMustMatchTheHeader) {
  ImageDecoder decoder(1 << 20);
  auto decoded = decoder.DecodeEncoded(Encoded(Encode(Gradient(64, 48), ".png"), 48, 64), "fe");
  ASSERT_FALSE(decoded.ok());
  EXPECT_EQ(FieldOf(decoded.status()), "fe.width");
}

TEST(ImageDecoderTest, AnUnstatedSizeIsTakenFromTheHeader) {
  ImageDecoder decoder(1 << 20);
  for (const char* extension : {".png", ".jpg"}) {
    SCOPED_TRACE(extension);
    const std::string file = Encode(Gradient(64, 48), extension);
    auto decoded = decoder.DecodeEncoded(Encoded(file, 0, 0), "fe");
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(decoded->cols, 64);
    EXPECT_EQ(decoded->rows, 48);
    // One side stated, the other left to the header: the stated one is checked.
    EXPECT_TRUE(decoder.DecodeEncoded(Encoded(file, 64, 0), "fe").ok());
    EXPECT_TRUE(decoder.DecodeEncoded(Encoded(file, 0, 48), "fe").ok());
    EXPECT_EQ(FieldOf(decoder.DecodeEncoded(Encoded(file, 0, 47), "fe").status()), "fe.height");
    EXPECT_EQ(FieldOf(decoder.DecodeEncoded(Encoded(file, 63, 0), "fe").status()), "fe.width");
    EXPECT_EQ(FieldOf(decoder.DecodeEncoded(Encoded(file, -64, 48), "fe").status()), "fe.width");
  }
  // The pixel limit holds for a size taken from the header too.
  auto huge = decoder.DecodeEncoded(Encoded(PngHeaderClaiming(100000, 100000), 0, 0), "fe");
  EXPECT_EQ(huge.status().code(), absl::StatusCode::kResourceExhausted);
}

// Found by image_decoder_fuzzer (RELIABILITY.md §12.1): sides of 2^32 - 1
// made width * height overflow int64 and wrap negative, under the limit.
TEST(ImageDecoderTest, SidesWhoseProductOverflowsAreRefusedByTheLimit) {
  const ImageDecoder decoder(1 << 20);
  for (uint32_t side : {0xFFFFFFFFu, 0xC0000000u}) {
    auto decoded =
        decoder.DecodeEncoded(Encoded(PngHeaderClaiming(side, side), 0, 0), "frame.encoded_image");
    EXPECT_EQ(decoded.status().code(), absl::StatusCode::kResourceExhausted) << side;
    EXPECT_EQ(FieldOf(decoded.status()), "frame.encoded_image.data");
  }
  // Just over and just under the limit, one long side.
  EXPECT_EQ(decoder.DecodeEncoded(Encoded(PngHeaderClaiming((1 << 20) + 1, 1), 0, 0), "f")
                .status()
                .code(),
            absl::StatusCode::kResourceExhausted);
  EXPECT_NE(decoder.DecodeEncoded(Encoded(PngHeaderClaiming(1 << 20, 1), 0, 0), "f")
                .status()
                .code(),
            absl::StatusCode::kResourceExhausted);
}

TEST(ImageDecoderTest, CorruptBodyWithValidFramingIsInvalid) {
  ImageDecoder decoder(1 << 20);
  std::string png = Encode(Gradient(64, 48), ".png");
  for (size_t i = 40; i + 20 < png.size(); ++i) png[i] = static_cast<char>(png[i] ^ 0x55);
  auto decoded = decoder.DecodeEncoded(Encoded(png, 64, 48), "fe");
  ASSERT_FALSE(decoded.ok());
  EXPECT_EQ(decoded.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ImageDecoderTest, RawImagesAreCheckedAndConverted) {
  ImageDecoder decoder(1000);
  topos::v1::RawImage raw;
  raw.set_width(2);
  raw.set_height(1);
  raw.set_pixel_format(topos::v1::PIXEL_FORMAT_RGB8);
  raw.set_data(std::string("\x01\x02\x03\x04\x05\x06", 6));
  auto bgr = decoder.DecodeRaw(raw, "frame.raw_image");
  ASSERT_TRUE(bgr.ok()) << bgr.status();
  EXPECT_EQ(bgr->at<cv::Vec3b>(0, 0), cv::Vec3b(3, 2, 1));

  raw.set_data("short");
  EXPECT_EQ(FieldOf(decoder.DecodeRaw(raw, "frame.raw_image").status()), "frame.raw_image.data");
  raw.set_pixel_format(topos::v1::PIXEL_FORMAT_UNSPECIFIED);
  EXPECT_EQ(FieldOf(decoder.DecodeRaw(raw, "r").status()), "r.pixel_format");
  raw.set_width(0);
  EXPECT_EQ(FieldOf(decoder.DecodeRaw(raw, "r").status()), "r.width");
  raw.set_width(1000);
  raw.set_height(1000);
  EXPECT_EQ(decoder.DecodeRaw(raw, "r").status().code(), absl::StatusCode::kResourceExhausted);
}

}  // namespace
}  // namespace topos::server
