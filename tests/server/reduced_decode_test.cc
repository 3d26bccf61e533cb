// Reduced-scale JPEG decode (server/image_decoder.h): the working frame has
// the size the full decode gives, the map-default descriptor stays within a
// measured tolerance of the full decode's on real frames, grey stays grey,
// and frames too narrow for it (or PNGs) are decoded in full.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "base/field_status.h"
#include "core/bubble_descriptor.h"
#include "core/pipeline_options.h"
#include "core/working_size.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "server/describe_frame.h"
#include "server/image_decoder.h"
#include "tests/support/test_data.h"

namespace topos::server {
namespace {

constexpr int kWorkingWidth = 640;  // the map default
const DecodeOptions kMapDecode{kWorkingWidth};

std::string Encode(const cv::Mat& image, const std::string& extension) {
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(extension, image, bytes, {cv::IMWRITE_JPEG_QUALITY, 90}));
  return std::string(bytes.begin(), bytes.end());
}

// Smooth colour with some texture, any size.
cv::Mat Pattern(int width, int height, int type = CV_8UC3) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) = cv::Vec3b((x / 3) % 256, (y / 2) % 256, ((x ^ y) / 5) % 256);
    }
  }
  if (type == CV_8UC1) cv::cvtColor(image, image, cv::COLOR_BGR2GRAY);
  return image;
}

topos::v1::EncodedImage Encoded(const std::string& data, int width = 0, int height = 0) {
  topos::v1::EncodedImage image;
  image.set_data(data);
  image.set_width(width);
  image.set_height(height);
  return image;
}

TEST(ReducedDecodeScaleTest, LargestScaleThatKeepsTheWorkingFrame) {
  EXPECT_EQ(ReducedDecodeScale(1280, 720, kMapDecode), 2);  // 640 x 360: exactly the width
  EXPECT_EQ(ReducedDecodeScale(1920, 1080, kMapDecode), 2);
  EXPECT_EQ(ReducedDecodeScale(2560, 1440, kMapDecode), 4);
  EXPECT_EQ(ReducedDecodeScale(4000, 3000, kMapDecode), 4);  // 1/8 would be 500 wide
  EXPECT_EQ(ReducedDecodeScale(5120, 2880, kMapDecode), 8);
  // Less than twice the working width, even though ceil(1279 / 2) = 640.
  EXPECT_EQ(ReducedDecodeScale(1279, 720, kMapDecode), 1);
  EXPECT_EQ(ReducedDecodeScale(960, 540, kMapDecode), 1);
  EXPECT_EQ(ReducedDecodeScale(1920, 1080, DecodeOptions()), 1);  // no working width
  // ceil(1281 / 2) x ceil(201 / 2) = 641 x 101 works at 640 x 101, the full
  // frame at 640 x 100: another geometry, so no reduction.
  EXPECT_EQ(WorkingSize(cv::Size(1281, 201), kWorkingWidth), cv::Size(640, 100));
  EXPECT_EQ(WorkingSize(cv::Size(641, 101), kWorkingWidth), cv::Size(640, 101));
  EXPECT_EQ(ReducedDecodeScale(1281, 201, kMapDecode), 1);
}

// Real JPEGs of awkward sizes: the decoded frame is ceil(w / n) x ceil(h / n)
// and its working size is the full decode's.
TEST(ReducedDecodeTest, WorkingFrameSizeIsTheFullDecodes) {
  const ImageDecoder decoder(64 << 20);
  struct Case {
    int width, height, scale;
  };
  for (const Case& c :
       std::vector<Case>{{1280, 720, 2},
                         {1281, 721, 2},
                         {1283, 722, 2},
                         {1920, 1080, 2},
                         {1921, 1081, 2},
                         // 961 x 540 works at 640 x 360, the full frame at 640 x 359
                         {1921, 1079, 1},
                         {2600, 1463, 4},
                         {5130, 2885, 8},
                         {1281, 201, 1},
                         {1279, 720, 1}}) {
    SCOPED_TRACE(::testing::Message() << c.width << " x " << c.height);
    const std::string jpeg = Encode(Pattern(c.width, c.height), ".jpg");
    absl::StatusOr<cv::Mat> full = decoder.DecodeEncoded(Encoded(jpeg), "f");
    absl::StatusOr<cv::Mat> reduced =
        decoder.DecodeEncoded(Encoded(jpeg, c.width, c.height), "f", kMapDecode);
    ASSERT_TRUE(full.ok()) << full.status();
    ASSERT_TRUE(reduced.ok()) << reduced.status();
    EXPECT_EQ(full->size(), cv::Size(c.width, c.height));
    EXPECT_EQ(reduced->size(),
              cv::Size((c.width + c.scale - 1) / c.scale, (c.height + c.scale - 1) / c.scale));
    EXPECT_EQ(reduced->type(), CV_8UC3);
    EXPECT_GE(reduced->cols, kWorkingWidth);
    EXPECT_EQ(WorkingSize(reduced->size(), kWorkingWidth),
              WorkingSize(full->size(), kWorkingWidth));
  }
}

TEST(ReducedDecodeTest, GreyJpegDecodesToOneChannel) {
  const ImageDecoder decoder(16 << 20);
  const std::string grey = Encode(Pattern(1920, 1080, CV_8UC1), ".jpg");
  absl::StatusOr<cv::Mat> reduced = decoder.DecodeEncoded(Encoded(grey), "f", kMapDecode);
  ASSERT_TRUE(reduced.ok()) << reduced.status();
  EXPECT_EQ(reduced->type(), CV_8UC1);
  EXPECT_EQ(reduced->size(), cv::Size(960, 540));
  absl::StatusOr<cv::Mat> full = decoder.DecodeEncoded(Encoded(grey), "f");
  ASSERT_TRUE(full.ok()) << full.status();
  EXPECT_EQ(full->type(), CV_8UC1);
}

TEST(ReducedDecodeTest, NarrowFramesAndPngsDecodeInFull) {
  const ImageDecoder decoder(16 << 20);
  for (const cv::Size size : {cv::Size(960, 540), cv::Size(1279, 720), cv::Size(640, 480)}) {
    absl::StatusOr<cv::Mat> decoded = decoder.DecodeEncoded(
        Encoded(Encode(Pattern(size.width, size.height), ".jpg")), "f", kMapDecode);
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(decoded->size(), size);
  }
  absl::StatusOr<cv::Mat> png =
      decoder.DecodeEncoded(Encoded(Encode(Pattern(1920, 1080), ".png")), "f", kMapDecode);
  ASSERT_TRUE(png.ok()) << png.status();
  EXPECT_EQ(png->size(), cv::Size(1920, 1080));
}

// A stated size is checked against the file's header, not the reduced frame.
TEST(ReducedDecodeTest, ClaimedSizeIsTheHeaders) {
  const ImageDecoder decoder(16 << 20);
  const std::string jpeg = Encode(Pattern(1920, 1080), ".jpg");
  EXPECT_TRUE(decoder.DecodeEncoded(Encoded(jpeg, 1920, 1080), "fe", kMapDecode).ok());
  EXPECT_EQ(FieldOf(decoder.DecodeEncoded(Encoded(jpeg, 960, 540), "fe", kMapDecode).status()),
            "fe.width");
  EXPECT_EQ(FieldOf(decoder.DecodeEncoded(Encoded(jpeg, 1920, 540), "fe", kMapDecode).status()),
            "fe.height");
  // The pixel limit is the full frame's too.
  const ImageDecoder small(1920 * 1080 - 1);
  EXPECT_EQ(small.DecodeEncoded(Encoded(jpeg), "fe", kMapDecode).status().code(),
            absl::StatusCode::kResourceExhausted);
  // And a truncated file is refused before any decode.
  EXPECT_EQ(
      FieldOf(decoder.DecodeEncoded(Encoded(jpeg.substr(0, jpeg.size() / 2)), "fe", kMapDecode)
                  .status()),
      "fe.data");
}

struct Difference {
  double descriptor = 0, value_mean = 0, value_variance = 0;
  double largest_value = 0;  // of the full decode's descriptors, for scale
  double cosine = 1;         // the least cosine similarity full vs reduced
  int frames = 0;
};

// Every 10th GardensPoint frame of `folder`, enlarged to `size` (bicubic,
// as a higher-resolution camera of the same view), through DescribeFrame
// with the map defaults, reduced vs full decode.
Difference MaxDifference(const std::filesystem::path& folder, cv::Size size) {
  const PipelineOptions options = DefaultPipelineOptions();
  EXPECT_EQ(options.descriptor.working_width, kWorkingWidth);
  const std::unique_ptr<BubbleDescriptor> extractor = *BubbleDescriptor::Create(options.descriptor);
  const ImageDecoder decoder(64 << 20);
  Difference max;
  const std::vector<std::filesystem::path> images = testing::ListImages(folder);
  for (size_t i = 0; i < images.size(); i += 10) {
    const cv::Mat frame = cv::imread(images[i].string(), cv::IMREAD_UNCHANGED);
    EXPECT_FALSE(frame.empty()) << images[i];
    cv::Mat large;
    cv::resize(frame, large, size, 0, 0, cv::INTER_CUBIC);
    topos::v1::Frame request;
    *request.mutable_encoded_image() = Encoded(Encode(large, ".jpg"));
    absl::StatusOr<FrameFeatures> full =
        DescribeFrame(request, *extractor, decoder, DecodeOptions(), "frame", nullptr);
    absl::StatusOr<FrameFeatures> reduced =
        DescribeFrame(request, *extractor, decoder, kMapDecode, "frame", nullptr);
    EXPECT_TRUE(full.ok() && reduced.ok()) << images[i];
    if (!full.ok() || !reduced.ok()) continue;
    EXPECT_EQ(full->has_hue, reduced->has_hue);
    double dot = 0, full_norm = 0, reduced_norm = 0;
    for (size_t k = 0; k < full->descriptor.size(); ++k) {
      const double a = full->descriptor[k], b = reduced->descriptor[k];
      max.descriptor = std::max(max.descriptor, std::abs(a - b));
      max.largest_value = std::max(max.largest_value, std::abs(a));
      dot += a * b;
      full_norm += a * a;
      reduced_norm += b * b;
    }
    max.cosine = std::min(max.cosine, dot / std::sqrt(full_norm * reduced_norm));
    max.value_mean =
        std::max(max.value_mean, double{std::abs(full->value_mean - reduced->value_mean)});
    max.value_variance = std::max(max.value_variance,
                                  double{std::abs(full->value_variance - reduced->value_variance)});
    ++max.frames;
  }
  return max;
}

// The tolerance: just above the largest differences measured on these
// frames (2026-12-18, OpenCV 4.6 / libjpeg-turbo of Debian 12): per value
// 0.151 / 0.561 (day at 1280 x 720 / 1920 x 1080), 0.366 / 0.0886 (night at
// 1280 x 720 / 2560 x 1440) of values up to 20; least cosine similarity
// 0.9999974; informativeness mean 5.6e-4, variance 8.3e-5. libjpeg's scaled
// IDCT is not INTER_AREA's box mean (and its chroma upsampling differs), so
// the pixels differ by a few levels; every run prints its figures.
constexpr double kMaxValueDifference = 0.6;
constexpr double kMinCosine = 0.999995;
constexpr double kMaxMeanDifference = 1e-3;
constexpr double kMaxVarianceDifference = 1e-4;

TEST(ReducedDecodeDescriptorTest, MapDefaultDescriptorWithinToleranceOnRealFrames) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  struct Case {
    const char* folder;
    cv::Size size;
  };
  for (const Case& c : {Case{"day_right", {1280, 720}}, Case{"day_right", {1920, 1080}},
                        Case{"night_right", {1280, 720}}, Case{"night_right", {2560, 1440}}}) {
    const Difference d = MaxDifference(gp / c.folder, c.size);
    std::printf(
        "%s %dx%d: %d frames, max |descriptor diff| %.3g (largest value %.3g), least cosine "
        "%.7f, value_mean %.3g, variance %.3g\n",
        c.folder, c.size.width, c.size.height, d.frames, d.descriptor, d.largest_value, d.cosine,
        d.value_mean, d.value_variance);
    EXPECT_EQ(d.frames, 20);
    EXPECT_LE(d.descriptor, kMaxValueDifference) << c.folder;
    EXPECT_GE(d.cosine, kMinCosine) << c.folder;
    EXPECT_LE(d.value_mean, kMaxMeanDifference) << c.folder;
    EXPECT_LE(d.value_variance, kMaxVarianceDifference) << c.folder;
    // Not vacuous: the reduced path did run and changed something.
    EXPECT_GT(d.descriptor, 0) << c.folder;
  }
}

}  // namespace
}  // namespace topos::server
