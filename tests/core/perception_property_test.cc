// Perception properties on real frames: does an illumination method make the
// intensity block of the bubble descriptor less sensitive to a global change
// of the lighting than no method at all (thesis §2.3-2.7)?
//
// For each GardensPoint day frame and each photometric change below, the
// chi-square distance sum (x - y)^2 / (x + y + eps) between the intensity
// blocks (values 0-499) of the changed and the original frame is averaged over
// the frames, per method, and compared with the same average for NONE.
//
// The thesis's claims, asserted here:
//   - adaptive gamma, histogram equalisation and gamma DCT: darkening and
//     brightening move the descriptor less than with no method (except
//     adaptive gamma under a clipped gain, which does not hold: see
//     KnownGapAdaptiveGammaDoesNotDampAClippedGain);
//   - camera model and Wiener: a global scale of the intensities (darkening
//     x0.5) moves it less (both are built on log-ratios, which a global scale
//     leaves unchanged up to 8-bit rounding).
// The full table is printed so the weaker cases stay visible; see the
// comments at the assertions for what does and does not hold.
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "core/bubble_descriptor.h"
#include "core/illumination.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "tests/support/test_data.h"

namespace topos {
namespace {

enum class Change { kDarken, kBrightenGain, kBrightenGamma, kColourCast };

constexpr Change kChanges[] = {Change::kDarken, Change::kBrightenGain, Change::kBrightenGamma,
                               Change::kColourCast};

const char* ChangeName(Change change) {
  switch (change) {
    case Change::kDarken:
      return "darken x0.5";
    case Change::kBrightenGain:
      return "gain x1.5 clipped";
    case Change::kBrightenGamma:
      return "gamma 0.6 (brighter)";
    case Change::kColourCast:
      return "warm cast (B x0.8, R x1.2)";
  }
  return "?";
}

cv::Mat Apply(Change change, const cv::Mat& frame) {
  cv::Mat out;
  switch (change) {
    case Change::kDarken:
      frame.convertTo(out, CV_8U, 0.5);
      break;
    case Change::kBrightenGain:
      frame.convertTo(out, CV_8U, 1.5);
      break;
    case Change::kBrightenGamma: {
      cv::Mat lut(1, 256, CV_8U);
      for (int v = 0; v < 256; ++v) {
        lut.at<uint8_t>(v) = cv::saturate_cast<uint8_t>(255.0 * std::pow(v / 255.0, 0.6));
      }
      cv::LUT(frame, lut, out);
      break;
    }
    case Change::kColourCast: {
      std::vector<cv::Mat> planes;
      cv::split(frame, planes);
      planes[0].convertTo(planes[0], CV_8U, 0.8);
      planes[2].convertTo(planes[2], CV_8U, 1.2);
      cv::merge(planes, out);
      break;
    }
  }
  return out;
}

double IntensityChiSquare(const FrameFeatures& a, const FrameFeatures& b) {
  double sum = 0;
  for (int i = kIntensityBlockBegin; i < kIntensityBlockBegin + kIntensityBlockLength; ++i) {
    const double x = a.descriptor[i];
    const double y = b.descriptor[i];
    sum += (x - y) * (x - y) / (x + y + 1e-12);
  }
  return sum;
}

class PerceptionPropertyTest : public ::testing::Test {
 protected:
  // distance_[method][change]: mean intensity chi-square over the frames.
  static void SetUpTestSuite() {
    auto gp = ::topos::testing::GardensPointDir();
    if (!gp) return;
    std::vector<cv::Mat> frames;
    for (const char* name : {"Image010.jpg", "Image060.jpg", "Image110.jpg", "Image160.jpg"}) {
      cv::Mat frame = cv::imread((*gp / "day_right" / name).string(), cv::IMREAD_COLOR);
      if (!frame.empty()) frames.push_back(frame);
    }
    if (frames.empty()) return;
    for (IlluminationMethod method :
         {IlluminationMethod::kNone, IlluminationMethod::kHistogramEqualization,
          IlluminationMethod::kGammaDct, IlluminationMethod::kCameraModel,
          IlluminationMethod::kWiener, IlluminationMethod::kAdaptiveGamma}) {
      BubbleDescriptorOptions options;
      options.illumination.method = method;
      auto descriptor = BubbleDescriptor::Create(options);
      ASSERT_TRUE(descriptor.ok()) << descriptor.status();
      for (Change change : kChanges) {
        double total = 0;
        for (const cv::Mat& frame : frames) {
          FrameFeatures original, changed;
          ASSERT_TRUE((*descriptor)->Compute(frame, &original).ok());
          ASSERT_TRUE((*descriptor)->Compute(Apply(change, frame), &changed).ok());
          total += IntensityChiSquare(original, changed);
        }
        distance_[method][change] = total / frames.size();
      }
      // For scale: the distance between different places (frame pairs).
      std::vector<FrameFeatures> features(frames.size());
      for (size_t i = 0; i < frames.size(); ++i) {
        ASSERT_TRUE((*descriptor)->Compute(frames[i], &features[i]).ok());
      }
      double total = 0;
      int pairs = 0;
      for (size_t i = 0; i < frames.size(); ++i) {
        for (size_t j = i + 1; j < frames.size(); ++j, ++pairs) {
          total += IntensityChiSquare(features[i], features[j]);
        }
      }
      between_places_[method] = pairs > 0 ? total / pairs : 0.0;
    }
    std::printf("%-24s", "intensity chi2");
    for (Change change : kChanges) std::printf(" | %26s", ChangeName(change));
    std::printf(" | %14s\n", "other places");
    for (const auto& [method, row] : distance_) {
      std::printf("%-24s", std::string(IlluminationMethodName(method)).c_str());
      for (Change change : kChanges) std::printf(" | %26.3e", row.at(change));
      std::printf(" | %14.3e\n", between_places_.at(method));
    }
  }

  void SetUp() override {
    if (distance_.empty()) GTEST_SKIP() << "GardensPointWalking is absent; skipping";
  }

  static double Distance(IlluminationMethod method, Change change) {
    return distance_.at(method).at(change);
  }
  static double None(Change change) { return Distance(IlluminationMethod::kNone, change); }

  static inline std::map<IlluminationMethod, std::map<Change, double>> distance_;
  static inline std::map<IlluminationMethod, double> between_places_;
};

TEST_F(PerceptionPropertyTest, NoneIsActuallyMovedByEveryChange) {
  // Otherwise the comparisons below would prove nothing.
  // (The intensity block's chi-square distances are small in absolute terms,
  // ~1e-5..1e-3, because a normalised response stays near 0.5 and rho = 1 +
  // value; only ratios matter here.)
  for (Change change : kChanges) EXPECT_GT(None(change), 1e-7) << ChangeName(change);
}

TEST_F(PerceptionPropertyTest, AdaptiveGammaDampsDarkeningAndGammaBrightening) {
  for (Change change : {Change::kDarken, Change::kBrightenGamma}) {
    EXPECT_LT(Distance(IlluminationMethod::kAdaptiveGamma, change), None(change))
        << ChangeName(change);
  }
}

// A claim of the thesis that does NOT hold here: after a clipped x1.5 gain,
// adaptive gamma's descriptor moves ~4 times MORE than with no method
// (measured 2.0e-3 against 4.9e-4 on these frames). Clipping flattens the
// highlights, and adaptive gamma's gamma > 1 for bright neighbourhoods then
// stretches what is left differently. Kept as a characterisation test: if it
// starts failing, the property has begun to hold and the docs must change.
TEST_F(PerceptionPropertyTest, KnownGapAdaptiveGammaDoesNotDampAClippedGain) {
  EXPECT_GT(Distance(IlluminationMethod::kAdaptiveGamma, Change::kBrightenGain),
            None(Change::kBrightenGain));
}

TEST_F(PerceptionPropertyTest, HistogramEqualisationDampsDarkeningAndBrightening) {
  for (Change change : {Change::kDarken, Change::kBrightenGain, Change::kBrightenGamma}) {
    EXPECT_LT(Distance(IlluminationMethod::kHistogramEqualization, change), None(change))
        << ChangeName(change);
  }
}

TEST_F(PerceptionPropertyTest, GammaDctDampsDarkeningAndBrightening) {
  for (Change change : {Change::kDarken, Change::kBrightenGain, Change::kBrightenGamma}) {
    EXPECT_LT(Distance(IlluminationMethod::kGammaDct, change), None(change)) << ChangeName(change);
  }
}

TEST_F(PerceptionPropertyTest, LogRatioMethodsIgnoreAGlobalScale) {
  EXPECT_LT(Distance(IlluminationMethod::kCameraModel, Change::kDarken), None(Change::kDarken));
  EXPECT_LT(Distance(IlluminationMethod::kWiener, Change::kDarken), None(Change::kDarken));
}

}  // namespace
}  // namespace topos
