#include "core/illumination.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/illumination_internal.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "tests/support/test_data.h"

namespace topos {
namespace {

namespace internal = illumination_internal;
using ::testing::HasSubstr;

constexpr IlluminationMethod kAllMethods[] = {
    IlluminationMethod::kNone,     IlluminationMethod::kHistogramEqualization,
    IlluminationMethod::kGammaDct, IlluminationMethod::kCameraModel,
    IlluminationMethod::kWiener,   IlluminationMethod::kAdaptiveGamma,
};

IlluminationOptions WithMethod(IlluminationMethod method) {
  IlluminationOptions options;
  options.method = method;
  return options;
}

// A deterministic BGR frame with smooth shading, edges and noise.
cv::Mat TexturedFrame(int width, int height, uint64_t seed = 1) {
  cv::Mat frame(height, width, CV_8UC3);
  cv::RNG rng(seed);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const double shade = 0.5 + 0.5 * std::sin(x * 0.05) * std::cos(y * 0.03);
      const bool stripe = ((x / 9 + y / 13) % 2) == 0;
      for (int c = 0; c < 3; ++c) {
        const double base = 255.0 * shade * (stripe ? 0.9 : 0.4) * (0.6 + 0.2 * c);
        frame.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(base + rng.gaussian(12.0));
      }
    }
  }
  return frame;
}

cv::Mat LoadGardensPoint(const std::filesystem::path& gp, const char* folder, int index) {
  const auto images = testing::ListImages(gp / folder);
  if (static_cast<int>(images.size()) <= index) return cv::Mat();
  return cv::imread(images[index].string(), cv::IMREAD_COLOR);
}

// Type, size, finiteness and range of an ApplyIllumination result.
void ExpectValidOutput(const absl::StatusOr<cv::Mat>& result, const cv::Mat& frame,
                       IlluminationMethod method) {
  ASSERT_TRUE(result.ok()) << result.status();
  const cv::Mat& out = *result;
  EXPECT_EQ(out.type(), IsSingleChannel(method) ? CV_32FC1 : CV_32FC3)
      << cv::typeToString(out.type());
  EXPECT_EQ(out.size(), frame.size());
  EXPECT_TRUE(cv::checkRange(out, /*quiet=*/true, nullptr, 0.0, 1.0 + 1e-7))
      << "values outside [0, 1] or NaN/Inf";
}

std::string SizeName(cv::Size size) {
  return std::to_string(size.width) + "x" + std::to_string(size.height);
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

// ---- Names ------------------------------------------------------------------

TEST(IlluminationNameTest, RoundTripsAllSixMethods) {
  for (IlluminationMethod method : kAllMethods) {
    auto parsed = ParseIlluminationMethod(IlluminationMethodName(method));
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    EXPECT_EQ(*parsed, method);
  }
  EXPECT_EQ(IlluminationMethodName(IlluminationMethod::kAdaptiveGamma), "adaptive_gamma");
  EXPECT_EQ(IlluminationMethodName(IlluminationMethod::kHistogramEqualization),
            "histogram_equalization");
}

TEST(IlluminationNameTest, UnknownNameIsInvalidArgument) {
  for (std::string_view name : {"", "Adaptive_Gamma", "gamma", "none "}) {
    auto parsed = ParseIlluminationMethod(name);
    EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument) << name;
  }
  EXPECT_THAT(std::string(ParseIlluminationMethod("retinex").status().message()),
              HasSubstr("retinex"));
}

TEST(IlluminationNameTest, SingleChannelMethods) {
  for (IlluminationMethod method : kAllMethods) {
    EXPECT_EQ(IsSingleChannel(method),
              method == IlluminationMethod::kCameraModel || method == IlluminationMethod::kWiener);
  }
}

// ---- Options ----------------------------------------------------------------

TEST(IlluminationOptionsTest, DefaultsAreTheThesisValuesAndValid) {
  IlluminationOptions options;
  EXPECT_TRUE(options.Validate().ok());
  EXPECT_EQ(options.method, IlluminationMethod::kAdaptiveGamma);
  EXPECT_DOUBLE_EQ(options.gdct_gamma, 0.45);
  EXPECT_EQ(options.gdct_low_frequencies, 5);
  EXPECT_DOUBLE_EQ(options.gdct_low_frequency_scale, 0.5);
  EXPECT_DOUBLE_EQ(options.gdct_mean, 0.3);
  EXPECT_DOUBLE_EQ(options.camera_alpha, 0.3975);
  EXPECT_DOUBLE_EQ(options.wiener_zeta, 0.05);
  EXPECT_DOUBLE_EQ(options.ag_gamma0, 0.4);
  EXPECT_NEAR(options.ag_delta_gamma, 0.0082, 1e-4);
}

TEST(IlluminationOptionsTest, RejectsEachBadFieldByName) {
  struct Case {
    const char* field;
    void (*spoil)(IlluminationOptions&);
  };
  const Case cases[] = {
      {"method", [](IlluminationOptions& o) { o.method = static_cast<IlluminationMethod>(42); }},
      {"gdct_gamma", [](IlluminationOptions& o) { o.gdct_gamma = 0.0; }},
      {"gdct_gamma", [](IlluminationOptions& o) { o.gdct_gamma = std::nan(""); }},
      {"gdct_low_frequencies", [](IlluminationOptions& o) { o.gdct_low_frequencies = -1; }},
      {"gdct_low_frequencies", [](IlluminationOptions& o) { o.gdct_low_frequencies = 1 << 20; }},
      {"gdct_low_frequency_scale", [](IlluminationOptions& o) { o.gdct_low_frequency_scale = -1; }},
      {"gdct_mean", [](IlluminationOptions& o) { o.gdct_mean = 0.0; }},
      {"gdct_mean", [](IlluminationOptions& o) { o.gdct_mean = 1.5; }},
      {"camera_alpha", [](IlluminationOptions& o) { o.camera_alpha = -0.1; }},
      {"camera_alpha", [](IlluminationOptions& o) { o.camera_alpha = 1.1; }},
      {"wiener_zeta", [](IlluminationOptions& o) { o.wiener_zeta = 0.0; }},
      {"wiener_zeta", [](IlluminationOptions& o) { o.wiener_zeta = INFINITY; }},
      {"ag_gamma0", [](IlluminationOptions& o) { o.ag_gamma0 = -0.4; }},
      {"ag_delta_gamma", [](IlluminationOptions& o) { o.ag_delta_gamma = -1.0; }},
      {"ag_neighbourhood_radius", [](IlluminationOptions& o) { o.ag_neighbourhood_radius = -1; }},
      {"ag_neighbourhood_radius",
       [](IlluminationOptions& o) { o.ag_neighbourhood_radius = 1 << 20; }},
  };
  for (const Case& c : cases) {
    IlluminationOptions options;
    c.spoil(options);
    const absl::Status status = options.Validate();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << c.field;
    EXPECT_THAT(std::string(status.message()), HasSubstr(c.field));
    // ApplyIllumination refuses the same options.
    EXPECT_EQ(ApplyIllumination(TexturedFrame(8, 8), options).status().code(),
              absl::StatusCode::kInvalidArgument);
  }
}

TEST(IlluminationOptionsTest, AcceptsBoundaryValues) {
  IlluminationOptions options;
  options.gdct_low_frequencies = 0;
  options.gdct_mean = 1.0;
  options.camera_alpha = 0.0;
  options.ag_neighbourhood_radius = 0;
  options.ag_delta_gamma = 0.0;
  EXPECT_TRUE(options.Validate().ok());
  options.camera_alpha = 1.0;
  EXPECT_TRUE(options.Validate().ok());
}

// ---- Bad input ----------------------------------------------------------------

TEST(IlluminationInputTest, BadFramesAreInvalidArgument) {
  struct Case {
    cv::Mat frame;
    const char* expected;
  };
  const int dims3[] = {4, 4, 4};
  const Case cases[] = {
      {cv::Mat(), "empty"},
      {cv::Mat(4, 4, CV_8UC2, cv::Scalar::all(1)), "channels"},
      {cv::Mat(4, 4, CV_8UC4, cv::Scalar::all(1)), "channels"},
      {cv::Mat(4, 4, CV_16UC3, cv::Scalar::all(1)), "CV_16UC3"},
      {cv::Mat(4, 4, CV_32FC3, cv::Scalar::all(0.5)), "CV_32FC3"},
      {cv::Mat(4, 4, CV_32FC1, cv::Scalar::all(0.5)), "8-bit"},
      {cv::Mat(3, dims3, CV_8UC1, cv::Scalar::all(1)), "2-D"},
  };
  for (IlluminationMethod method : kAllMethods) {
    for (const Case& c : cases) {
      auto result = ApplyIllumination(c.frame, WithMethod(method));
      EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument)
          << IlluminationMethodName(method) << " " << c.expected;
      EXPECT_THAT(std::string(result.status().message()), HasSubstr(c.expected));
    }
  }
}

// ---- Properties every method must have -----------------------------------------

class EveryMethodTest : public ::testing::TestWithParam<IlluminationMethod> {};

INSTANTIATE_TEST_SUITE_P(Illumination, EveryMethodTest, ::testing::ValuesIn(kAllMethods),
                         [](const ::testing::TestParamInfo<IlluminationMethod>& info) {
                           return std::string(IlluminationMethodName(info.param));
                         });

TEST_P(EveryMethodTest, RealFramesDayAndNight) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  for (const char* folder : {"day_right", "night_right"}) {
    const cv::Mat frame = LoadGardensPoint(gp, folder, 100);
    ASSERT_FALSE(frame.empty()) << folder;
    auto result = ApplyIllumination(frame, WithMethod(GetParam()));
    ExpectValidOutput(result, frame, GetParam());
    std::vector<cv::Mat> bgr;
    cv::split(frame, bgr);
    const bool grey =
        cv::countNonZero(bgr[0] != bgr[1]) == 0 && cv::countNonZero(bgr[1] != bgr[2]) == 0;
    if (grey && GetParam() == IlluminationMethod::kCameraModel) {
      // The night frames are stored as grey: R = G = B has no chromaticity.
      EXPECT_EQ(cv::countNonZero(*result), 0) << folder;
      continue;
    }
    cv::Scalar mean, stddev;
    cv::meanStdDev(result->reshape(1), mean, stddev);
    EXPECT_GT(stddev[0], 0.02) << folder << ": the output lost all contrast";
  }
}

TEST_P(EveryMethodTest, DegenerateImagesGiveFiniteOutput) {
  std::vector<cv::Mat> frames = {
      cv::Mat(6, 8, CV_8UC3, cv::Scalar::all(0)),       // black
      cv::Mat(6, 8, CV_8UC3, cv::Scalar::all(255)),     // saturated
      cv::Mat(5, 7, CV_8UC3, cv::Scalar(10, 200, 90)),  // constant colour, odd size
      cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(0)),
      cv::Mat(1, 1, CV_8UC3, cv::Scalar(30, 60, 250)),
      cv::Mat(1, 1, CV_8UC1, cv::Scalar::all(128)),
      TexturedFrame(17, 1),
      TexturedFrame(1, 23),
      TexturedFrame(2, 2),
      TexturedFrame(7, 5),
      TexturedFrame(33, 19),
      cv::Mat(9, 11, CV_8UC1, cv::Scalar::all(0)),
      cv::Mat(9, 11, CV_8UC1, cv::Scalar::all(255)),
  };
  // Half black, half saturated: zero and saturated pixels side by side.
  cv::Mat split(12, 12, CV_8UC3, cv::Scalar::all(0));
  split.colRange(6, 12).setTo(cv::Scalar::all(255));
  frames.push_back(split);
  for (const cv::Mat& frame : frames) {
    SCOPED_TRACE(SizeName(frame.size()) + " " + cv::typeToString(frame.type()));
    ExpectValidOutput(ApplyIllumination(frame, WithMethod(GetParam())), frame, GetParam());
  }
}

TEST_P(EveryMethodTest, GreyInputIsBgrWithEqualChannels) {
  cv::Mat grey;
  cv::cvtColor(TexturedFrame(41, 29, 7), grey, cv::COLOR_BGR2GRAY);
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  auto from_grey = ApplyIllumination(grey, WithMethod(GetParam()));
  auto from_bgr = ApplyIllumination(bgr, WithMethod(GetParam()));
  ExpectValidOutput(from_grey, grey, GetParam());
  ExpectValidOutput(from_bgr, bgr, GetParam());
  EXPECT_LE(MaxAbsDiff(*from_grey, *from_bgr), 1e-6);
}

TEST_P(EveryMethodTest, DeterministicAndIndependentOfMemoryLayout) {
  const cv::Mat big = TexturedFrame(90, 70, 3);
  const cv::Mat roi = big(cv::Rect(5, 7, 61, 43));  // not continuous
  ASSERT_FALSE(roi.isContinuous());
  const cv::Mat copy = roi.clone();
  auto a = ApplyIllumination(roi, WithMethod(GetParam()));
  auto b = ApplyIllumination(roi, WithMethod(GetParam()));
  auto c = ApplyIllumination(copy, WithMethod(GetParam()));
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(MaxAbsDiff(*a, *b), 0.0);
  EXPECT_EQ(MaxAbsDiff(*a, *c), 0.0);
}

TEST(IlluminationColourTest, ColourMethodsKeepColour) {
  const cv::Mat frame = TexturedFrame(32, 24, 5);
  for (IlluminationMethod method : kAllMethods) {
    if (IsSingleChannel(method)) continue;
    auto out = ApplyIllumination(frame, WithMethod(method));
    ASSERT_TRUE(out.ok());
    std::vector<cv::Mat> channels;
    cv::split(*out, channels);
    EXPECT_GT(MaxAbsDiff(channels[0], channels[2]), 0.01)
        << IlluminationMethodName(method) << ": colour collapsed to grey";
  }
}

// 4000 x 3000 is slow only in absolute terms; two methods cover the big-frame
// paths (box filter and line solves over long lines).
TEST(IlluminationLargeFrameTest, FourThousandByThreeThousand) {
  const cv::Mat small = TexturedFrame(400, 300, 11);
  cv::Mat frame;
  cv::resize(small, frame, cv::Size(4000, 3000), 0, 0, cv::INTER_NEAREST);
  for (IlluminationMethod method :
       {IlluminationMethod::kAdaptiveGamma, IlluminationMethod::kWiener}) {
    SCOPED_TRACE(std::string(IlluminationMethodName(method)));
    ExpectValidOutput(ApplyIllumination(frame, WithMethod(method)), frame, method);
  }
}

// ---- None ---------------------------------------------------------------------

TEST(IlluminationNoneTest, IsFrameOver255) {
  const cv::Mat frame = TexturedFrame(20, 10);
  auto out = ApplyIllumination(frame, WithMethod(IlluminationMethod::kNone));
  ASSERT_TRUE(out.ok());
  cv::Mat expected;
  frame.convertTo(expected, CV_32F, 1.0 / 255.0);
  EXPECT_LE(MaxAbsDiff(*out, expected), 1e-7);
  EXPECT_FLOAT_EQ(out->at<cv::Vec3f>(0, 0)[1], frame.at<cv::Vec3b>(0, 0)[1] / 255.0f);
}

// ---- Histogram equalisation -------------------------------------------------

// Hue in degrees of a CV_32FC3 BGR image in [0, 1] (cv::cvtColor float HSV).
cv::Mat Hsv(const cv::Mat& bgr_float) {
  cv::Mat hsv;
  cv::cvtColor(bgr_float, hsv, cv::COLOR_BGR2HSV);
  return hsv;
}

double HueDistance(float a, float b) {
  const double d = std::fabs(a - b);
  return std::min(d, 360.0 - d);
}

TEST(IlluminationHistogramTest, KeepsHueOfEveryUnclippedPixel) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const cv::Mat frame = LoadGardensPoint(gp, "day_right", 30);
  ASSERT_FALSE(frame.empty());
  auto out = ApplyIllumination(frame, WithMethod(IlluminationMethod::kHistogramEqualization));
  ASSERT_TRUE(out.ok());
  const cv::Mat before = Hsv(internal::ApplyNone(frame));
  const cv::Mat after = Hsv(*out);
  int checked = 0, coloured = 0;
  double worst = 0.0;
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const cv::Vec3f b = before.at<cv::Vec3f>(y, x);
      if (b[1] < 0.15f || b[2] < 0.1f) continue;  // hue is noise at low chroma
      ++coloured;
      const cv::Vec3f o = out->at<cv::Vec3f>(y, x);
      const bool clipped =
          std::min({o[0], o[1], o[2]}) <= 1e-4f || std::max({o[0], o[1], o[2]}) >= 1.0f - 1e-4f;
      if (clipped) continue;
      ++checked;
      worst = std::max(worst, HueDistance(b[0], after.at<cv::Vec3f>(y, x)[0]));
    }
  }
  ASSERT_GT(coloured, 1000);
  EXPECT_GT(checked, coloured / 2) << "most coloured pixels should stay in range";
  EXPECT_LT(worst, 0.5) << "degrees";
}

TEST(IlluminationHistogramTest, FlattensTheLumaHistogram) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  cv::Mat grey;  // grey input: no channel can clip, so the output luma is the target
  cv::cvtColor(LoadGardensPoint(gp, "day_right", 60), grey, cv::COLOR_BGR2GRAY);
  ASSERT_FALSE(grey.empty());
  auto out = ApplyIllumination(grey, WithMethod(IlluminationMethod::kHistogramEqualization));
  ASSERT_TRUE(out.ok());
  std::vector<cv::Mat> channels;
  cv::split(*out, channels);
  const double total = static_cast<double>(grey.total());
  for (double q : {0.1, 0.25, 0.5, 0.75, 0.9}) {
    const double below = cv::countNonZero(channels[1] <= q) / total;
    EXPECT_NEAR(below, q, 0.03) << "quantile " << q;
  }
}

TEST(IlluminationHistogramTest, MatchesOpenCvYCrCbRoundTripUpToRounding) {
  const cv::Mat frame = TexturedFrame(120, 90, 21);
  auto out = ApplyIllumination(frame, WithMethod(IlluminationMethod::kHistogramEqualization));
  ASSERT_TRUE(out.ok());
  cv::Mat ycrcb, expected8, expected;
  cv::cvtColor(frame, ycrcb, cv::COLOR_BGR2YCrCb);
  std::vector<cv::Mat> planes;
  cv::split(ycrcb, planes);
  cv::equalizeHist(planes[0], planes[0]);
  cv::merge(planes, ycrcb);
  cv::cvtColor(ycrcb, expected8, cv::COLOR_YCrCb2BGR);
  expected8.convertTo(expected, CV_32F, 1.0 / 255.0);
  // OpenCV rounds Y, Cr, Cb, the equalised Y and the result to 8 bits, which
  // moves a pixel by a level or two; where its rounded luma lands in the next
  // histogram bin it also moves by that bin's share of the cdf. On average
  // under one level, nowhere more than a few.
  EXPECT_LT(cv::mean(cv::abs(*out - expected))[0], 1.0 / 255.0);
  EXPECT_LE(MaxAbsDiff(*out, expected), 6.0 / 255.0);
}

// ---- Gamma DCT ----------------------------------------------------------------

TEST(IlluminationGammaDctTest, ZigZagOrder) {
  // (row, column) order 01 10 20 11 02 03 12 21 30 as cv::Point(column, row).
  const std::vector<cv::Point> expected = {{1, 0}, {0, 1}, {0, 2}, {1, 1}, {2, 0},
                                           {3, 0}, {2, 1}, {1, 2}, {0, 3}};
  EXPECT_EQ(internal::ZigZagLowFrequencies(8, 8, 9), expected);
  // One row: only column frequencies exist.
  EXPECT_EQ(internal::ZigZagLowFrequencies(1, 8, 3),
            (std::vector<cv::Point>{{1, 0}, {2, 0}, {3, 0}}));
  // A 2 x 2 image has three non-DC frequencies, whatever N_T asks for.
  EXPECT_EQ(internal::ZigZagLowFrequencies(2, 2, 5).size(), 3u);
  EXPECT_TRUE(internal::ZigZagLowFrequencies(1, 1, 5).empty());
  EXPECT_TRUE(internal::ZigZagLowFrequencies(8, 8, 0).empty());
}

// V^gamma of an 8-bit value image, in double.
cv::Mat GammaOf(const cv::Mat& value, double gamma) {
  cv::Mat v(value.size(), CV_64FC1);
  for (int y = 0; y < value.rows; ++y) {
    for (int x = 0; x < value.cols; ++x) {
      v.at<double>(y, x) = std::pow(value.at<uint8_t>(y, x) / 255.0, gamma);
    }
  }
  return v;
}

// Orthonormal DCT-II matrix: row k is the basis vector of frequency k.
cv::Mat DctMatrix(int n) {
  cv::Mat c(n, n, CV_64FC1);
  for (int k = 0; k < n; ++k) {
    for (int u = 0; u < n; ++u) {
      c.at<double>(k, u) =
          std::sqrt((k == 0 ? 1.0 : 2.0) / n) * std::cos(std::numbers::pi / n * (u + 0.5) * k);
    }
  }
  return c;
}

// The thesis recipe literally: full 2-D DCT, modify, full inverse DCT.
cv::Mat ReferenceGammaDct(const cv::Mat& value, const IlluminationOptions& o) {
  const int n1 = value.rows, n2 = value.cols;
  const cv::Mat c1 = DctMatrix(n1), c2 = DctMatrix(n2);
  cv::Mat a = c1 * GammaOf(value, o.gdct_gamma) * c2.t();
  // Zig-zag as a sort: by anti-diagonal, then up odd diagonals by row and
  // down even ones.
  std::vector<std::pair<int, int>> zigzag;
  for (int row = 0; row < n1; ++row) {
    for (int col = 0; col < n2; ++col) {
      if (row + col > 0) zigzag.emplace_back(row, col);
    }
  }
  auto key = [](std::pair<int, int> k) {
    const int s = k.first + k.second;
    return std::make_pair(s, s % 2 == 1 ? k.first : -k.first);
  };
  std::sort(zigzag.begin(), zigzag.end(), [&](auto a, auto b) { return key(a) < key(b); });
  int damped = 0;
  for (auto [row, col] : zigzag) {
    if (damped == o.gdct_low_frequencies) break;
    if (row >= n1 || col >= n2) continue;
    a.at<double>(row, col) *= o.gdct_low_frequency_scale;
    ++damped;
  }
  a.at<double>(0, 0) = std::pow(o.gdct_mean, o.gdct_gamma) * std::sqrt(1.0 * n1 * n2);
  return c1.t() * a * c2;
}

// Largest |a - b| of a float image against a double one.
double MaxAbsDiffToDouble(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat a64;
  a.convertTo(a64, CV_64F);
  return cv::norm(a64, b, cv::NORM_INF);
}

cv::Mat RandomValue(int rows, int cols, uint64_t seed) {
  cv::Mat value(rows, cols, CV_8UC1);
  cv::RNG(seed).fill(value, cv::RNG::UNIFORM, 0, 256);
  return value;
}

TEST(IlluminationGammaDctTest, MatchesFullDctAtEverySize) {
  for (cv::Size size : {cv::Size(5, 7), cv::Size(1, 1), cv::Size(9, 1), cv::Size(1, 3),
                        cv::Size(2, 2), cv::Size(16, 12), cv::Size(31, 17)}) {
    SCOPED_TRACE(SizeName(size));
    const cv::Mat value = RandomValue(size.height, size.width, 3);
    for (int low : {0, 1, 5, 10}) {
      IlluminationOptions options;
      options.gdct_low_frequencies = low;
      const cv::Mat fast = internal::GammaDctIntensity(value, options);
      EXPECT_LT(MaxAbsDiffToDouble(fast, ReferenceGammaDct(value, options)), 1e-5)
          << "N_T = " << low;
    }
  }
}

TEST(IlluminationGammaDctTest, MatchesCvDctOnARealFrame) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  cv::Mat frame;
  cv::resize(LoadGardensPoint(gp, "night_right", 50), frame, cv::Size(160, 90));
  const cv::Mat value = internal::ValueChannel(frame);
  IlluminationOptions options;
  cv::Mat gamma_v;
  value.convertTo(gamma_v, CV_32F, 1.0 / 255.0);
  cv::pow(gamma_v, options.gdct_gamma, gamma_v);
  cv::Mat a;
  cv::dct(gamma_v, a);  // orthonormal 2-D DCT-II (even sizes)
  for (cv::Point k :
       {cv::Point(1, 0), cv::Point(0, 1), cv::Point(0, 2), cv::Point(1, 1), cv::Point(2, 0)}) {
    a.at<float>(k) *= 0.5f;
  }
  a.at<float>(0, 0) = static_cast<float>(std::pow(0.3, 0.45) * std::sqrt(160.0 * 90.0));
  cv::Mat expected;
  cv::idct(a, expected);
  EXPECT_LT(MaxAbsDiff(internal::GammaDctIntensity(value, options), expected), 1e-4);
}

TEST(IlluminationGammaDctTest, MeanIsMeanToTheGamma) {
  for (cv::Size size : {cv::Size(1, 1), cv::Size(7, 5), cv::Size(64, 48), cv::Size(33, 1)}) {
    for (double mean : {0.3, 0.7}) {
      IlluminationOptions options;
      options.gdct_mean = mean;
      const cv::Mat intensity =
          internal::GammaDctIntensity(RandomValue(size.height, size.width, 9), options);
      EXPECT_NEAR(cv::mean(intensity)[0], std::pow(mean, 0.45), 1e-5) << SizeName(size);
    }
  }
}

// Methods that replace V keep H and S: each channel is scaled by V_new / V.
TEST(IlluminationGammaDctTest, ValueMethodsKeepHueAndSaturation) {
  const cv::Mat frame = TexturedFrame(64, 48, 13);
  const cv::Mat before = Hsv(internal::ApplyNone(frame));
  for (IlluminationMethod method :
       {IlluminationMethod::kGammaDct, IlluminationMethod::kAdaptiveGamma}) {
    auto out = ApplyIllumination(frame, WithMethod(method));
    ASSERT_TRUE(out.ok());
    const cv::Mat after = Hsv(*out);
    for (int y = 0; y < frame.rows; ++y) {
      for (int x = 0; x < frame.cols; ++x) {
        const cv::Vec3f b = before.at<cv::Vec3f>(y, x), a = after.at<cv::Vec3f>(y, x);
        if (b[2] < 0.02f || a[2] < 0.02f) continue;  // too dark for hue to be defined
        ASSERT_LT(HueDistance(a[0], b[0]), 0.5) << IlluminationMethodName(method);
        ASSERT_NEAR(a[1], b[1], 2e-3) << IlluminationMethodName(method);
      }
    }
  }
}

// ---- Camera model ----------------------------------------------------------------

// A = log G - alpha log B - (1 - alpha) log R with channels (c + 1) / 256.
cv::Mat RawCameraModel(const cv::Mat& frame, double alpha) {
  cv::Mat raw(frame.size(), CV_64FC1);
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const cv::Vec3b p = frame.at<cv::Vec3b>(y, x);
      auto l = [](int c) { return std::log((c + 1.0) / 256.0); };
      raw.at<double>(y, x) = l(p[1]) - alpha * l(p[0]) - (1.0 - alpha) * l(p[2]);
    }
  }
  return raw;
}

TEST(IlluminationCameraModelTest, IsTheLiteralFormulaStretched) {
  const cv::Mat frame = TexturedFrame(37, 23, 17);
  auto out = ApplyIllumination(frame, WithMethod(IlluminationMethod::kCameraModel));
  ASSERT_TRUE(out.ok());
  cv::Mat expected = RawCameraModel(frame, 0.3975);
  cv::normalize(expected, expected, 0.0, 1.0, cv::NORM_MINMAX);
  expected.convertTo(expected, CV_32F);
  EXPECT_LT(MaxAbsDiff(*out, expected), 1e-5);
}

TEST(IlluminationCameraModelTest, GlobalScaleOfRgbChangesOnlyThroughTheOffset) {
  cv::Mat frame(40, 50, CV_8UC3);
  cv::RNG(23).fill(frame, cv::RNG::UNIFORM, 60, 121);
  const cv::Mat doubled = frame * 2;  // <= 240, nothing saturates
  auto a = ApplyIllumination(frame, WithMethod(IlluminationMethod::kCameraModel));
  auto b = ApplyIllumination(doubled, WithMethod(IlluminationMethod::kCameraModel));
  ASSERT_TRUE(a.ok() && b.ok());
  // Without the +1 offset, A would be exactly scale-invariant. With it, each
  // log moves by dev(c) = log((2c + 1) / (2c + 2)), which for c in [60, 120]
  // lies in an interval of width w. G's move minus a weighted average of B's
  // and R's is then at most w, and after min-max at most 4 w / raw range.
  const double w = std::log(241.0 / 242.0) - std::log(121.0 / 122.0);
  double lo, hi;
  cv::minMaxLoc(RawCameraModel(frame, 0.3975), &lo, &hi);
  const double bound = 4.0 * w / (hi - lo);
  EXPECT_LT(MaxAbsDiff(*a, *b), bound);
  // The test can tell: the same pixels with R and B swapped are far apart.
  cv::Mat swapped;
  cv::cvtColor(frame, swapped, cv::COLOR_BGR2RGB);
  auto c = ApplyIllumination(swapped, WithMethod(IlluminationMethod::kCameraModel));
  ASSERT_TRUE(c.ok());
  EXPECT_GT(MaxAbsDiff(*a, *c), 5 * bound);
}

// ---- Wiener -------------------------------------------------------------------

// (zeta I + D^T D) eta = zeta f on every row (or column) of f, by a dense
// LU solve (cv::solve) in double.
cv::Mat DenseWienerEta(const cv::Mat& f, double zeta, bool along_rows) {
  const cv::Mat lines = along_rows ? f : cv::Mat(f.t());  // one line per row
  const int n = lines.cols;
  cv::Mat m = zeta * cv::Mat::eye(n, n, CV_64FC1);
  if (n > 1) {
    cv::Mat d = cv::Mat::zeros(n - 1, n, CV_64FC1);
    for (int i = 0; i + 1 < n; ++i) {
      d.at<double>(i, i) = -1.0;
      d.at<double>(i, i + 1) = 1.0;
    }
    m += d.t() * d;
  }
  cv::Mat eta_columns;  // each column the solution for one line
  cv::solve(m, zeta * lines.t(), eta_columns, cv::DECOMP_LU);
  const cv::Mat eta = eta_columns.t();
  return along_rows ? eta : cv::Mat(eta.t());
}

TEST(IlluminationWienerTest, ThomasSolveMatchesDenseSolve) {
  for (cv::Size size :
       {cv::Size(9, 7), cv::Size(6, 1), cv::Size(1, 5), cv::Size(1, 1), cv::Size(40, 30)}) {
    SCOPED_TRACE(SizeName(size));
    for (double zeta : {0.05, 0.5, 3.0}) {
      const cv::Mat grey = RandomValue(size.height, size.width, 31);
      cv::Mat f(grey.size(), CV_64FC1);
      for (int y = 0; y < grey.rows; ++y) {
        for (int x = 0; x < grey.cols; ++x) {
          f.at<double>(y, x) = std::log(std::max<int>(grey.at<uint8_t>(y, x), 1));
        }
      }
      const cv::Mat expected =
          f - 0.5 * (DenseWienerEta(f, zeta, true) + DenseWienerEta(f, zeta, false));
      EXPECT_LT(MaxAbsDiffToDouble(internal::WienerReflectance(grey, zeta), expected), 1e-5)
          << "zeta " << zeta;
    }
  }
}

TEST(IlluminationWienerTest, RemovesASmoothIlluminationGradient) {
  // Reflectance texture under a strong left-to-right illumination ramp: the
  // Wiener output should look like the texture, not like the ramp.
  cv::Mat texture(60, 80, CV_64FC1), lit(60, 80, CV_8UC1);
  for (int y = 0; y < 60; ++y) {
    for (int x = 0; x < 80; ++x) {
      texture.at<double>(y, x) = ((x / 4 + y / 4) % 2) ? 0.9 : 0.45;
      const double light = 20.0 + 280.0 * x / 79.0;  // 14x brighter on the right
      lit.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(light * texture.at<double>(y, x));
    }
  }
  auto out = ApplyIllumination(lit, WithMethod(IlluminationMethod::kWiener));
  ASSERT_TRUE(out.ok());
  // Left and right halves: similar mean after, very different before.
  const cv::Mat left = (*out)(cv::Rect(4, 4, 30, 52)), right = (*out)(cv::Rect(46, 4, 30, 52));
  EXPECT_LT(std::fabs(cv::mean(left)[0] - cv::mean(right)[0]), 0.1);
  cv::Mat lit_float;
  lit.convertTo(lit_float, CV_32F, 1.0 / 255.0);
  EXPECT_GT(cv::mean(lit_float(cv::Rect(46, 4, 30, 52)))[0] -
                cv::mean(lit_float(cv::Rect(4, 4, 30, 52)))[0],
            0.3);
}

// ---- Adaptive gamma ----------------------------------------------------------

// The thesis formula pixel by pixel: V' by summing the mirrored window,
// pow() for every pixel.
cv::Mat ReferenceAdaptiveGamma(const cv::Mat& value, const IlluminationOptions& o) {
  const int r = o.ag_neighbourhood_radius;
  cv::Mat out(value.size(), CV_64FC1);
  for (int y = 0; y < value.rows; ++y) {
    for (int x = 0; x < value.cols; ++x) {
      double sum = 0.0;
      for (int dy = -r; dy <= r; ++dy) {
        for (int dx = -r; dx <= r; ++dx) {
          const int yy = cv::borderInterpolate(y + dy, value.rows, cv::BORDER_REFLECT_101);
          const int xx = cv::borderInterpolate(x + dx, value.cols, cv::BORDER_REFLECT_101);
          sum += value.at<uint8_t>(yy, xx);
        }
      }
      const double local_mean = sum / ((2.0 * r + 1) * (2.0 * r + 1));
      const double gamma = o.ag_gamma0 + o.ag_delta_gamma * local_mean;
      out.at<double>(y, x) = std::pow(value.at<uint8_t>(y, x) / 255.0, gamma);
    }
  }
  return out;
}

TEST(IlluminationAdaptiveGammaTest, FastPathMatchesPerPixelPowWithinStatedBound) {
  std::vector<cv::Mat> frames = {TexturedFrame(57, 41, 2), cv::Mat(1, 1, CV_8UC3, cv::Scalar(9)),
                                 TexturedFrame(3, 20, 4)};
  if (auto gp = testing::GardensPointDir()) {
    for (const char* folder : {"day_right", "night_right"}) {
      cv::Mat small;
      cv::resize(LoadGardensPoint(*gp, folder, 140), small, cv::Size(96, 54), 0, 0, cv::INTER_AREA);
      frames.push_back(small);
    }
  }
  for (int radius : {0, 2, 7, 30}) {
    IlluminationOptions options;
    options.ag_neighbourhood_radius = radius;
    for (const cv::Mat& frame : frames) {
      SCOPED_TRACE(SizeName(frame.size()) + " r=" + std::to_string(radius));
      const cv::Mat value = internal::ValueChannel(frame);
      const cv::Mat expected = ReferenceAdaptiveGamma(value, options);
      const cv::Mat fast = internal::AdaptiveGammaIntensity(value, options);
      // Header: interpolation error <= 3e-5, plus float rounding.
      EXPECT_LT(MaxAbsDiffToDouble(fast, expected), 3.5e-5);

      // And the full method: stretch, then scale BGR by V_new / V.
      auto out = ApplyIllumination(frame, options);
      ASSERT_TRUE(out.ok());
      double lo, hi;
      cv::minMaxLoc(expected, &lo, &hi);
      const double range = hi - lo;
      if (range < 1e-3) continue;
      double worst_bgr = 0.0;
      for (int y = 0; y < value.rows; ++y) {
        for (int x = 0; x < value.cols; ++x) {
          const double v_new = (expected.at<double>(y, x) - lo) / range;
          const int v = value.at<uint8_t>(y, x);
          for (int c = 0; c < 3; ++c) {
            const double want = v == 0 ? v_new : v_new * frame.at<cv::Vec3b>(y, x)[c] / v;
            worst_bgr = std::max(worst_bgr, std::fabs(out->at<cv::Vec3f>(y, x)[c] - want));
          }
        }
      }
      EXPECT_LT(worst_bgr, 2 * 3.5e-5 / range + 1e-5);
    }
  }
}

TEST(IlluminationAdaptiveGammaTest, WindowLargerThanTheImage) {
  IlluminationOptions options;
  options.ag_neighbourhood_radius = IlluminationOptions::kMaxNeighbourhoodRadius;
  for (const cv::Mat& frame : {cv::Mat(1, 1, CV_8UC3, cv::Scalar(40, 80, 120)),
                               TexturedFrame(5, 3, 8), TexturedFrame(40, 30, 9)}) {
    SCOPED_TRACE(SizeName(frame.size()));
    ExpectValidOutput(ApplyIllumination(frame, options), frame, IlluminationMethod::kAdaptiveGamma);
  }
  // Mirrored windows far wider than the image still average real pixels: the
  // 5 x 3 case against the per-pixel reference (a smaller radius keeps the
  // reference quick; 50 is already ten times the image).
  options.ag_neighbourhood_radius = 50;
  const cv::Mat value = internal::ValueChannel(TexturedFrame(5, 3, 8));
  EXPECT_LT(MaxAbsDiffToDouble(internal::AdaptiveGammaIntensity(value, options),
                               ReferenceAdaptiveGamma(value, options)),
            3.5e-5);
}

TEST(IlluminationAdaptiveGammaTest, TableRowsAreIntegerMeans) {
  IlluminationOptions options;
  const cv::Mat table = internal::AdaptiveGammaTable(options);
  ASSERT_EQ(table.size(), cv::Size(256, 257));
  for (int m : {0, 1, 100, 254, 255}) {
    for (int v : {0, 1, 17, 128, 255}) {
      const double expected = std::pow(v / 255.0, 0.4 + options.ag_delta_gamma * m);
      EXPECT_NEAR(table.at<float>(m, v), expected, 1e-6) << m << " " << v;
    }
  }
  EXPECT_EQ(MaxAbsDiff(table.row(256), table.row(255)), 0.0);
}

TEST(IlluminationAdaptiveGammaTest, BrightensDarkSurroundsAndDarkensBrightOnes) {
  // The same pixel value 100 in a dark and in a bright neighbourhood: gamma
  // < 1 in the dark lifts it, gamma > 1 in the bright pulls it down.
  cv::Mat value(31, 62, CV_8UC1, cv::Scalar(20));
  value.colRange(31, 62).setTo(230);
  value.at<uint8_t>(15, 15) = 100;
  value.at<uint8_t>(15, 46) = 100;
  const cv::Mat out = internal::AdaptiveGammaIntensity(value, IlluminationOptions());
  EXPECT_GT(out.at<float>(15, 15), 100.0f / 255.0f);
  EXPECT_LT(out.at<float>(15, 46), 100.0f / 255.0f);
}

// ApplyIlluminationPlanes against its plain reference, PlanesOfIlluminated
// of ApplyIllumination: the 8-bit colour bit for bit, the grey up to float
// rounding (the value methods apply the grey weights in another order).
void ExpectPlanesMatchReference(const cv::Mat& frame, IlluminationMethod method,
                                const std::string& what) {
  auto illuminated = ApplyIllumination(frame, WithMethod(method));
  ASSERT_TRUE(illuminated.ok()) << illuminated.status();
  IlluminatedPlanes expected;
  PlanesOfIlluminated(*illuminated, &expected);
  IlluminatedPlanes actual;
  ASSERT_TRUE(ApplyIlluminationPlanes(frame, WithMethod(method), &actual).ok());
  ASSERT_EQ(actual.grey.type(), CV_32FC1) << what;
  ASSERT_EQ(actual.grey.size(), frame.size()) << what;
  EXPECT_LE(MaxAbsDiff(actual.grey, expected.grey), 1e-6) << what;
  ASSERT_EQ(actual.colour8.empty(), expected.colour8.empty()) << what;
  if (!expected.colour8.empty()) {
    ASSERT_EQ(actual.colour8.type(), CV_8UC3) << what;
    EXPECT_EQ(MaxAbsDiff(actual.colour8, expected.colour8), 0.0) << what;
  }
}

TEST(IlluminationPlanesTest, MatchThePlainPlanesForEveryMethod) {
  // 37 columns: the 16-pixel loops and their scalar tails.
  for (IlluminationMethod method : kAllMethods) {
    const std::string name(IlluminationMethodName(method));
    ExpectPlanesMatchReference(TexturedFrame(64, 48), method, name + " textured");
    ExpectPlanesMatchReference(TexturedFrame(37, 21, 3), method, name + " odd width");
    cv::Mat grey;
    cv::cvtColor(TexturedFrame(40, 30, 5), grey, cv::COLOR_BGR2GRAY);
    ExpectPlanesMatchReference(grey, method, name + " grey");
    cv::Mat dark = TexturedFrame(48, 32, 7) / 8;
    dark(cv::Rect(0, 0, 20, 10)).setTo(cv::Scalar::all(0));  // black pixels have no hue
    ExpectPlanesMatchReference(dark, method, name + " dark with black");
    ExpectPlanesMatchReference(cv::Mat(16, 16, CV_8UC3, cv::Scalar(90, 90, 90)), method,
                               name + " flat");
  }
}

TEST(IlluminationPlanesTest, MatchThePlainPlanesOnGardensPoint) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  for (const char* folder : {"day_right", "night_right"}) {
    const cv::Mat frame = LoadGardensPoint(gp, folder, 30);
    ASSERT_FALSE(frame.empty());
    for (IlluminationMethod method : kAllMethods) {
      ExpectPlanesMatchReference(frame, method,
                                 std::string(folder) + " " +
                                     std::string(IlluminationMethodName(method)));
    }
  }
}

TEST(IlluminationPlanesTest, ReusesBuffersAndRefusesWhatApplyIlluminationRefuses) {
  IlluminatedPlanes planes;
  const cv::Mat frame = TexturedFrame(64, 48);
  ASSERT_TRUE(ApplyIlluminationPlanes(frame, WithMethod(IlluminationMethod::kGammaDct), &planes)
                  .ok());
  const uchar* grey = planes.grey.data;
  const uchar* colour = planes.colour8.data;
  ASSERT_TRUE(ApplyIlluminationPlanes(TexturedFrame(64, 48, 2),
                                      WithMethod(IlluminationMethod::kGammaDct), &planes)
                  .ok());
  EXPECT_EQ(planes.grey.data, grey);
  EXPECT_EQ(planes.colour8.data, colour);

  IlluminationOptions bad = WithMethod(IlluminationMethod::kGammaDct);
  bad.gdct_gamma = -1.0;
  EXPECT_EQ(ApplyIlluminationPlanes(frame, bad, &planes).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ApplyIlluminationPlanes(cv::Mat(), WithMethod(IlluminationMethod::kNone), &planes)
                .code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace topos
