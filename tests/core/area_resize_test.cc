#include "core/area_resize.h"

#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "tests/support/test_data.h"

namespace topos {
namespace {

// Uniform noise of `type`: every source value differs from its neighbours,
// so any change of weight or order shows.
cv::Mat Noise(cv::Size size, int type, uint64_t seed) {
  cv::Mat out(size, type);
  cv::RNG rng(seed);
  if (CV_MAT_DEPTH(type) == CV_32F) {
    rng.fill(out, cv::RNG::UNIFORM, 0.0, 1.0);
  } else {
    rng.fill(out, cv::RNG::UNIFORM, 0, 256);
  }
  return out;
}

// Bit for bit: the byte images of the two results are the same.
void ExpectSameAsOpenCv(const cv::Mat& src, cv::Size size, const std::string& what) {
  cv::Mat expected;
  cv::resize(src, expected, size, 0, 0, cv::INTER_AREA);
  cv::Mat actual;
  ResizeArea(src, size, actual);
  ASSERT_EQ(actual.type(), expected.type()) << what;
  ASSERT_EQ(actual.size(), expected.size()) << what;
  const size_t row_bytes = expected.cols * expected.elemSize();
  int differing_rows = 0;
  for (int y = 0; y < expected.rows; ++y) {
    if (std::memcmp(actual.ptr(y), expected.ptr(y), row_bytes) != 0) ++differing_rows;
  }
  EXPECT_EQ(differing_rows, 0) << what << ": rows that differ from cv::resize";
}

TEST(AreaResizeTest, EqualsCvResizeBitForBitOnNoise) {
  // The descriptor's own shrinks (960 x 540 and 1280 x 720 to the working
  // width, any frame to the gradient block's 128 x 64) and awkward ones:
  // factors just above 1, odd sizes, one row or column out.
  const std::vector<std::pair<cv::Size, cv::Size>> cases = {
      {{960, 540}, {640, 360}}, {{1280, 720}, {640, 360}}, {{640, 480}, {128, 64}},
      {{640, 360}, {128, 64}},  {{1000, 750}, {640, 480}}, {{641, 481}, {640, 480}},
      {{97, 53}, {13, 7}},      {{300, 7}, {128, 1}},      {{7, 300}, {1, 128}},
      {{33, 33}, {32, 10}},
  };
  uint64_t seed = 1;
  for (const auto& [from, to] : cases) {
    for (const int type : {CV_8UC1, CV_8UC3, CV_32FC1}) {
      const std::string what = std::to_string(from.width) + "x" + std::to_string(from.height) +
                               " -> " + std::to_string(to.width) + "x" +
                               std::to_string(to.height) + " type " + std::to_string(type);
      ExpectSameAsOpenCv(Noise(from, type, seed++), to, what);
    }
  }
}

TEST(AreaResizeTest, EqualsCvResizeOnARealFrameAndItsRegion) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const cv::Mat frame = cv::imread((gp / "day_right" / "Image000.jpg").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(frame.empty());
  cv::Mat large;
  cv::resize(frame, large, cv::Size(960, 540), 0, 0, cv::INTER_LINEAR);
  ExpectSameAsOpenCv(large, cv::Size(640, 360), "960x540 frame");
  // A region is not continuous: rows are read through their own pointers.
  ExpectSameAsOpenCv(large(cv::Rect(17, 9, 900, 500)), cv::Size(640, 356), "region");
  cv::Mat grey;
  cv::cvtColor(large, grey, cv::COLOR_BGR2GRAY);
  ExpectSameAsOpenCv(grey, cv::Size(128, 64), "grey frame");
  cv::Mat grey32;
  grey.convertTo(grey32, CV_32F, 1.0 / 255.0);
  ExpectSameAsOpenCv(grey32, cv::Size(128, 64), "float grey frame");
}

TEST(AreaResizeTest, OtherCasesAreCvResizeItself) {
  // Enlarging, integer factors, other types: OpenCV's own paths.
  ExpectSameAsOpenCv(Noise({40, 30}, CV_8UC3, 7), {100, 70}, "enlarge");
  ExpectSameAsOpenCv(Noise({640, 480}, CV_8UC3, 8), {320, 240}, "factor 2");
  ExpectSameAsOpenCv(Noise({640, 480}, CV_32FC3, 9), {128, 64}, "CV_32FC3");
  ExpectSameAsOpenCv(Noise({640, 480}, CV_16UC1, 10), {128, 64}, "CV_16UC1");
  ExpectSameAsOpenCv(Noise({5, 5}, CV_8UC1, 11), {5, 5}, "same size");
}

TEST(AreaResizeTest, ReusesAnOutputOfTheRightSize) {
  const cv::Mat src = Noise({960, 540}, CV_8UC3, 12);
  cv::Mat dst(cv::Size(640, 360), CV_8UC3);
  const uchar* data = dst.data;
  ResizeArea(src, cv::Size(640, 360), dst);
  EXPECT_EQ(dst.data, data);
}

}  // namespace
}  // namespace topos
