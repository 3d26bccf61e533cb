// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "core/bubble_descriptor.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <thread>
#include <vector>

#include "core/bubble_invariants.h"
#include "core/illumination.h"
#include "core/pan_tilt_table.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "tests/core/bubble_reference.h"
#include "tests/support/test_data.h"

namespace topos {
namespace {

using ::topos::testing::ReferenceCompute;
using ::topos::testing::ReferenceFromIlluminated;
using ::topos::testing::ReferenceInvariants;
using ::topos::testing::ReferenceSurface;

constexpr IlluminationMethod kAllMethods[] = {
    IlluminationMethod::kNone,     IlluminationMethod::kHistogramEqualization,
    IlluminationMethod::kGammaDct, IlluminationMethod::kCameraModel,
    IlluminationMethod::kWiener,   IlluminationMethod::kAdaptiveGamma,
};

std::unique_ptr<BubbleDescriptor> MakeDescriptor(BubbleDescriptorOptions options = {}) {
  absl::StatusOr<std::unique_ptr<BubbleDescriptor>> descriptor = BubbleDescriptor::Create(options);
  EXPECT_TRUE(descriptor.ok()) << descriptor.status();
  return descriptor.ok() ? *std::move(descriptor) : nullptr;
}

BubbleDescriptorOptions WithMethod(IlluminationMethod method) {
  BubbleDescriptorOptions options;
  options.illumination.method = method;
  return options;
}

// Every value of the fast path within 1e-4 relative (1e-4 absolute below 1)
// of the reference.
// The largest relative difference seen so far, printed by the GardensPoint test.
double max_relative_difference = 0.0;

void ExpectMatchesReference(const FrameFeatures& fast, const FrameFeatures& reference) {
  ASSERT_EQ(fast.descriptor.size(), static_cast<size_t>(kBubbleDescriptorLength));
  ASSERT_EQ(reference.descriptor.size(), static_cast<size_t>(kBubbleDescriptorLength));
  int mismatches = 0;
  for (int i = 0; i < kBubbleDescriptorLength && mismatches < 5; ++i) {
    const double scale = std::max(1.0, std::abs(double{reference.descriptor[i]}));
    max_relative_difference =
        std::max(max_relative_difference,
                 std::abs(double{fast.descriptor[i]} - reference.descriptor[i]) / scale);
    const double tolerance = 1e-4 * scale;
    if (std::abs(fast.descriptor[i] - reference.descriptor[i]) > tolerance) {
      ADD_FAILURE() << "value " << i << ": fast " << fast.descriptor[i] << " reference "
                    << reference.descriptor[i];
      ++mismatches;
    }
  }
  EXPECT_EQ(fast.has_hue, reference.has_hue);
  EXPECT_NEAR(fast.value_mean, reference.value_mean, 1e-6);
  EXPECT_NEAR(fast.value_variance, reference.value_variance, 1e-6);
}

void ExpectFiniteNonNegative(const FrameFeatures& features) {
  ASSERT_EQ(features.descriptor.size(), static_cast<size_t>(kBubbleDescriptorLength));
  for (int i = 0; i < kBubbleDescriptorLength; ++i) {
    ASSERT_TRUE(std::isfinite(features.descriptor[i])) << "value " << i;
    ASSERT_GE(features.descriptor[i], 0.0f) << "value " << i;
  }
  EXPECT_TRUE(std::isfinite(features.value_mean));
  EXPECT_TRUE(std::isfinite(features.value_variance));
}

// A deterministic colour test card: gradients, stripes, a disc and noise.
cv::Mat SyntheticFrame(int width, int height, int seed) {
  cv::Mat frame(height, width, CV_8UC3);
  cv::RNG rng(seed);
  for (int i = 0; i < height; ++i) {
    for (int j = 0; j < width; ++j) {
      const int stripes = ((j / 7 + i / 11) % 2) * 60;
      frame.at<cv::Vec3b>(i, j) =
          cv::Vec3b(cv::saturate_cast<uint8_t>(255 * j / std::max(1, width)),
                    cv::saturate_cast<uint8_t>(stripes + 80),
                    cv::saturate_cast<uint8_t>(255 * i / std::max(1, height)));
    }
  }
  cv::circle(frame, cv::Point(width / 3, height / 2), std::max(1, height / 4),
             cv::Scalar(20, 200, 240), cv::FILLED);
  cv::Mat noise(frame.size(), CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 40);
  frame += noise;
  return frame;
}

cv::Mat ToUnitFloat(const cv::Mat& frame8) {
  cv::Mat out;
  frame8.convertTo(out, frame8.channels() == 3 ? CV_32FC3 : CV_32FC1, 1.0 / 255.0);
  return out;
}

// ---- Pan/tilt table -------------------------------------------------------

TEST(PanTiltTableTest, CellsTileTheFrameAndFloorFixesTheDoubleWidthBinZero) {
  absl::StatusOr<PanTiltTable> table = BuildPanTiltTable(640, 480, 466.0);
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_EQ(table->pan_degrees.front(), -35);
  EXPECT_EQ(table->pan_degrees.back(), 34);
  EXPECT_EQ(table->pan_bins(), 70);
  EXPECT_EQ(table->tilt_degrees.front(), -28);
  EXPECT_EQ(table->tilt_degrees.back(), 27);
  EXPECT_EQ(table->tilt_bins(), 56);
  EXPECT_EQ(table->pan_begin.front(), 0);
  EXPECT_EQ(table->pan_begin.back(), 640);
  EXPECT_EQ(table->tilt_begin.back(), 480);
  // Consecutive degrees. The central bins span f tan(1 deg) = 8.1 columns;
  // truncation toward zero made bin 0 about twice that (17 columns).
  for (int p = 1; p < table->pan_bins(); ++p) {
    EXPECT_EQ(table->pan_degrees[p], table->pan_degrees[p - 1] + 1);
  }
  for (int p = 0; p < table->pan_bins(); ++p) {
    const int width = table->pan_begin[p + 1] - table->pan_begin[p];
    EXPECT_GE(width, 1);
    if (std::abs(table->pan_degrees[p]) <= 5) {
      EXPECT_GE(width, 8) << "pan bin " << table->pan_degrees[p];
      EXPECT_LE(width, 9) << "pan bin " << table->pan_degrees[p];
    }
  }
  // Every column's bin agrees with the per-pixel formula.
  for (int p = 0; p < table->pan_bins(); ++p) {
    for (int j = table->pan_begin[p]; j < table->pan_begin[p + 1]; ++j) {
      ASSERT_EQ(PixelAngleDegrees(j, 640, 466.0), table->pan_degrees[p]);
    }
  }
}

TEST(PanTiltTableTest, TinyFramesAndBadGeometry) {
  absl::StatusOr<PanTiltTable> one = BuildPanTiltTable(1, 1, 0.7);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->cells(), 1);
  EXPECT_FALSE(BuildPanTiltTable(0, 5, 466.0).ok());
  EXPECT_FALSE(BuildPanTiltTable(5, 5, 0.0).ok());
  EXPECT_FALSE(BuildPanTiltTable(5, 5, std::nan("")).ok());
}

TEST(PanTiltTableTest, CacheReturnsTheSameTable) {
  PanTiltTableCache cache(2);
  auto a = cache.Get(640, 480, 466.0);
  auto b = cache.Get(640, 480, 466.0);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->get(), b->get());
  ASSERT_TRUE(cache.Get(320, 240, 233.0).ok());
  ASSERT_TRUE(cache.Get(100, 100, 73.0).ok());  // evicts 640x480
  auto c = cache.Get(640, 480, 466.0);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->get(), c->get());
  EXPECT_EQ((*a)->pan_begin, (*c)->pan_begin);
}

// ---- Double-Fourier invariants --------------------------------------------

TEST(BubbleInvariantsTest, MatchesTheLiteralSums) {
  std::vector<int> pans, tilts;
  for (int p = -30; p <= 29; ++p) pans.push_back(p);
  for (int t = -20; t <= 22; ++t) tilts.push_back(t);
  cv::RNG rng(7);
  Eigen::MatrixXd values(pans.size(), tilts.size());
  ReferenceSurface surface;
  for (size_t p = 0; p < pans.size(); ++p) {
    for (size_t t = 0; t < tilts.size(); ++t) {
      values(p, t) = rng.uniform(0.0, 1.0);
      surface[{pans[p], tilts[t]}] = values(p, t);
    }
  }
  std::vector<float> fast(kBubbleBlockLength);
  ComputeBubbleInvariants(MakeHarmonicBasis(pans, tilts), values, fast.data());
  const std::vector<double> reference = ReferenceInvariants(surface);
  for (int i = 0; i < kBubbleBlockLength; ++i) {
    EXPECT_NEAR(fast[i], reference[i], 1e-5 * std::max(1.0, reference[i])) << i;
  }
}

TEST(BubbleInvariantsTest, InvariantToPanRotationOfAFullBubble) {
  std::vector<int> pans, tilts;
  for (int p = 0; p < 360; ++p) pans.push_back(p);
  for (int t = -30; t <= 30; ++t) tilts.push_back(t);
  const HarmonicBasis basis = MakeHarmonicBasis(pans, tilts);
  cv::RNG rng(11);
  Eigen::MatrixXd surface(360, tilts.size());
  for (int p = 0; p < 360; ++p) {
    for (size_t t = 0; t < tilts.size(); ++t) {
      // Structured (so the invariants are far from trivial) plus noise.
      surface(p, t) = 0.5 + 0.3 * std::sin(3.0 * p * std::numbers::pi / 180.0 + 0.1 * t) +
                      0.2 * rng.uniform(0.0, 1.0);
    }
  }
  std::vector<float> original(kBubbleBlockLength);
  ComputeBubbleInvariants(basis, surface, original.data());
  for (int k : {1, 17, 90, 200, 359}) {
    Eigen::MatrixXd rotated(360, tilts.size());
    for (int p = 0; p < 360; ++p) rotated.row((p + k) % 360) = surface.row(p);
    std::vector<float> turned(kBubbleBlockLength);
    ComputeBubbleInvariants(basis, rotated, turned.data());
    for (int i = 0; i < kBubbleBlockLength; ++i) {
      EXPECT_NEAR(turned[i], original[i], 1e-5 * std::max(1.0f, original[i]))
          << "rotation " << k << " value " << i;
    }
  }
  // ...while a change of the surface itself changes them.
  Eigen::MatrixXd changed = surface;
  changed.block(40, 10, 30, 20).array() += 0.3;
  std::vector<float> other(kBubbleBlockLength);
  ComputeBubbleInvariants(basis, changed, other.data());
  double difference = 0;
  for (int i = 0; i < kBubbleBlockLength; ++i) difference += std::abs(other[i] - original[i]);
  EXPECT_GT(difference, 1e-2);
}

// ---- Hue gating ------------------------------------------------------------

TEST(GatedHueCodeTest, FollowsTheOriginalsIntent) {
  const BubbleDescriptorOptions options;               // val 10..255, sat 10
  EXPECT_EQ(GatedHueCode(100, 200, 9, options), 0);    // too dark
  EXPECT_EQ(GatedHueCode(100, 5, 100, options), 1);    // dark grey
  EXPECT_EQ(GatedHueCode(100, 5, 200, options), 254);  // light grey
  EXPECT_EQ(GatedHueCode(100, 5, 255, options), 255);  // white
  EXPECT_EQ(GatedHueCode(0, 10, 10, options), 38);     // chromatic red
  EXPECT_EQ(GatedHueCode(179, 255, 255, options), 217);
}

// ---- Fast path equals the literal reference ----------------------------------

TEST(BubbleDescriptorTest, MatchesReferenceOnGeneratedImages) {
  const auto descriptor = MakeDescriptor();
  ASSERT_NE(descriptor, nullptr);
  struct Case {
    int width, height;
  };
  for (const Case& c :
       {Case{640, 480}, Case{333, 201}, Case{64, 48}, Case{7, 5}, Case{1, 1}, Case{2, 40}}) {
    SCOPED_TRACE(::testing::Message() << c.width << "x" << c.height);
    const cv::Mat frame = SyntheticFrame(c.width, c.height, c.width + c.height);
    // Colour path: the frame itself as the "illuminated" image.
    FrameFeatures fast;
    ASSERT_TRUE(descriptor->ComputeFromIlluminated(ToUnitFloat(frame), frame, &fast).ok());
    ExpectMatchesReference(
        fast, ReferenceFromIlluminated(descriptor->options(), descriptor->filter_bank(),
                                       ToUnitFloat(frame), frame));
    // Single-channel path, hue from the frame.
    cv::Mat grey8;
    cv::cvtColor(frame, grey8, cv::COLOR_BGR2GRAY);
    ASSERT_TRUE(descriptor->ComputeFromIlluminated(ToUnitFloat(grey8), frame, &fast).ok());
    ExpectMatchesReference(
        fast, ReferenceFromIlluminated(descriptor->options(), descriptor->filter_bank(),
                                       ToUnitFloat(grey8), frame));
    // Grey camera frame.
    ASSERT_TRUE(descriptor->ComputeFromIlluminated(ToUnitFloat(grey8), grey8, &fast).ok());
    ExpectMatchesReference(
        fast, ReferenceFromIlluminated(descriptor->options(), descriptor->filter_bank(),
                                       ToUnitFloat(grey8), grey8));
  }
}

TEST(BubbleDescriptorTest, MatchesReferenceWithAnotherWorkingWidth) {
  BubbleDescriptorOptions options;
  options.working_width = 320;  // 15 x 15 filters
  const auto descriptor = MakeDescriptor(options);
  ASSERT_NE(descriptor, nullptr);
  ASSERT_EQ(descriptor->filter_bank().size(), 15);
  const cv::Mat frame = SyntheticFrame(300, 200, 3);
  FrameFeatures fast;
  ASSERT_TRUE(descriptor->ComputeFromIlluminated(ToUnitFloat(frame), frame, &fast).ok());
  ExpectMatchesReference(fast, ReferenceFromIlluminated(options, descriptor->filter_bank(),
                                                        ToUnitFloat(frame), frame));
}

TEST(BubbleDescriptorTest, MatchesReferenceOnGardensPointForEveryMethod) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const std::vector<cv::Mat> frames = {
      cv::imread((gp / "day_right" / "Image050.jpg").string(), cv::IMREAD_COLOR),
      cv::imread((gp / "night_right" / "Image120.jpg").string(), cv::IMREAD_COLOR),
  };
  for (IlluminationMethod method : kAllMethods) {
    SCOPED_TRACE(IlluminationMethodName(method));
    const auto descriptor = MakeDescriptor(WithMethod(method));
    ASSERT_NE(descriptor, nullptr);
    for (const cv::Mat& frame : frames) {
      ASSERT_FALSE(frame.empty());
      FrameFeatures fast;
      ASSERT_TRUE(descriptor->Compute(frame, &fast).ok());
      ExpectFiniteNonNegative(fast);
      ExpectMatchesReference(
          fast, ReferenceCompute(descriptor->options(), descriptor->filter_bank(), frame));
    }
  }
  std::printf("largest relative difference fast vs reference so far: %.3g\n",
              max_relative_difference);
}

TEST(BubbleDescriptorTest, ConcurrentComputeGivesTheSameResults) {
  const auto descriptor = MakeDescriptor();
  ASSERT_NE(descriptor, nullptr);
  std::vector<cv::Mat> frames;
  std::vector<FrameFeatures> expected(4);
  for (int i = 0; i < 4; ++i) {
    frames.push_back(SyntheticFrame(320 + 40 * i, 240, i));  // different sizes: different tables
    ASSERT_TRUE(descriptor->Compute(frames[i], &expected[i]).ok());
  }
  std::vector<std::vector<FrameFeatures>> results(4, std::vector<FrameFeatures>(8));
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int k = 0; k < 8; ++k) {
        if (!descriptor->Compute(frames[(t + k) % 4], &results[t][k]).ok()) return;
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < 4; ++t) {
    for (int k = 0; k < 8; ++k) {
      EXPECT_EQ(results[t][k].descriptor, expected[(t + k) % 4].descriptor) << t << " " << k;
    }
  }
}

// ---- Geometry ----------------------------------------------------------------

TEST(BubbleDescriptorTest, DayAndNightGardensPointFramesShareTheirCells) {
  const auto descriptor = MakeDescriptor();
  ASSERT_NE(descriptor, nullptr);
  // 960x540 day frames become 640x360 working frames, like the night frames.
  absl::StatusOr<cv::Mat> day = descriptor->ToWorkingSize(cv::Mat(540, 960, CV_8UC3));
  ASSERT_TRUE(day.ok());
  EXPECT_EQ(day->size(), cv::Size(640, 360));
  EXPECT_DOUBLE_EQ(descriptor->FocalLengthForWidth(640), 466.0);
  EXPECT_DOUBLE_EQ(descriptor->FocalLengthForWidth(320), 233.0);
  absl::StatusOr<cv::Mat> small = descriptor->ToWorkingSize(cv::Mat(10, 20, CV_8UC1));
  ASSERT_TRUE(small.ok());
  EXPECT_EQ(small->size(), cv::Size(20, 10));
}

// ---- Determinism, fingerprint --------------------------------------------------

TEST(BubbleDescriptorTest, DeterministicAcrossCallsAndInstances) {
  const auto first = MakeDescriptor();
  const auto second = MakeDescriptor();
  ASSERT_TRUE(first && second);
  const cv::Mat frame = SyntheticFrame(640, 480, 1);
  FrameFeatures a, b, c;
  ASSERT_TRUE(first->Compute(frame, &a).ok());
  ASSERT_TRUE(first->Compute(frame, &b).ok());
  ASSERT_TRUE(second->Compute(frame, &c).ok());
  EXPECT_EQ(a.descriptor, b.descriptor);
  EXPECT_EQ(a.descriptor, c.descriptor);
  EXPECT_EQ(a.value_mean, c.value_mean);
  EXPECT_EQ(first->fingerprint(), second->fingerprint());
  EXPECT_EQ(first->name(), "bubble");
  EXPECT_EQ(first->length(), 600);
}

TEST(BubbleDescriptorTest, FingerprintCoversEveryOption) {
  const uint64_t base = MakeDescriptor()->fingerprint();
  std::vector<BubbleDescriptorOptions> variants(9);
  variants[0].illumination.method = IlluminationMethod::kNone;
  variants[1].illumination.ag_gamma0 = 0.5;
  variants[2].focal_length_px = 550;
  variants[3].reference_width = 320;
  variants[4].working_width = 480;
  variants[5].val_lower = 30;
  variants[6].val_upper = 230;
  variants[7].sat_lower = 30;
  variants[8].single_channel_hue = SingleChannelHue::kNone;
  std::vector<uint64_t> seen = {base};
  for (const BubbleDescriptorOptions& options : variants) {
    const auto descriptor = MakeDescriptor(options);
    ASSERT_NE(descriptor, nullptr);
    EXPECT_EQ(std::count(seen.begin(), seen.end(), descriptor->fingerprint()), 0);
    seen.push_back(descriptor->fingerprint());
  }
}

// ---- Hue modes, statistics -------------------------------------------------------

TEST(BubbleDescriptorTest, SingleChannelWithoutHueHasAZeroHueBlock) {
  BubbleDescriptorOptions options;
  options.single_channel_hue = SingleChannelHue::kNone;
  const auto descriptor = MakeDescriptor(options);
  ASSERT_NE(descriptor, nullptr);
  const cv::Mat frame = SyntheticFrame(160, 120, 5);
  cv::Mat grey;
  cv::cvtColor(ToUnitFloat(frame), grey, cv::COLOR_BGR2GRAY);
  FrameFeatures features;
  ASSERT_TRUE(descriptor->ComputeFromIlluminated(grey, frame, &features).ok());
  EXPECT_FALSE(features.has_hue);
  ASSERT_EQ(features.descriptor.size(), 600u);
  for (int i = kHueBlockBegin; i < kBubbleDescriptorLength; ++i) {
    ASSERT_EQ(features.descriptor[i], 0.0f);
  }
  EXPECT_GT(features.descriptor[0], 0.0f);
  // Colour images keep their hue whatever the mode.
  ASSERT_TRUE(descriptor->ComputeFromIlluminated(ToUnitFloat(frame), frame, &features).ok());
  EXPECT_TRUE(features.has_hue);
  EXPECT_GT(features.descriptor[kHueBlockBegin], 0.0f);
}

TEST(BubbleDescriptorTest, ValueStatisticsComeFromTheCameraFrame) {
  const auto descriptor = MakeDescriptor();
  ASSERT_NE(descriptor, nullptr);
  const cv::Mat grey(120, 160, CV_8UC3, cv::Scalar(128, 128, 128));
  // Even if the illuminated image were white, a uniform mid-grey frame has
  // mean 128/255 and no variance.
  const cv::Mat white(120, 160, CV_32FC3, cv::Scalar(1, 1, 1));
  FrameFeatures features;
  ASSERT_TRUE(descriptor->ComputeFromIlluminated(white, grey, &features).ok());
  EXPECT_NEAR(features.value_mean, 128.0 / 255.0, 1e-6);
  EXPECT_NEAR(features.value_variance, 0.0, 1e-9);
  // Left half black, right half white: cells are pure, so mean ~ 1/2 and
  // variance ~ 1/4.
  cv::Mat halves(120, 160, CV_8UC3, cv::Scalar(0, 0, 0));
  halves(cv::Rect(80, 0, 80, 120)).setTo(cv::Scalar(255, 255, 255));
  ASSERT_TRUE(descriptor->ComputeFromIlluminated(ToUnitFloat(halves), halves, &features).ok());
  EXPECT_NEAR(features.value_mean, 0.5, 0.05);
  EXPECT_NEAR(features.value_variance, 0.25, 0.03);
}

// ---- Extreme frames ----------------------------------------------------------------

TEST(BubbleDescriptorTest, ExtremeFramesGiveFiniteDescriptors) {
  for (IlluminationMethod method : {IlluminationMethod::kNone, IlluminationMethod::kAdaptiveGamma,
                                    IlluminationMethod::kWiener}) {
    SCOPED_TRACE(IlluminationMethodName(method));
    const auto descriptor = MakeDescriptor(WithMethod(method));
    ASSERT_NE(descriptor, nullptr);
    const std::vector<cv::Mat> frames = {
        cv::Mat(480, 640, CV_8UC3, cv::Scalar(0, 0, 0)),
        cv::Mat(480, 640, CV_8UC3, cv::Scalar(255, 255, 255)),
        cv::Mat(1, 1, CV_8UC3, cv::Scalar(10, 20, 30)),
        cv::Mat(1, 1, CV_8UC1, cv::Scalar(0)),
        cv::Mat(3000, 4000, CV_8UC3, cv::Scalar(90, 120, 200)),
        cv::Mat(240, 320, CV_8UC1, cv::Scalar(77)),
    };
    for (const cv::Mat& frame : frames) {
      SCOPED_TRACE(::testing::Message()
                   << frame.cols << "x" << frame.rows << "x" << frame.channels());
      FrameFeatures features;
      const absl::Status status = descriptor->Compute(frame, &features);
      ASSERT_TRUE(status.ok()) << status;
      ExpectFiniteNonNegative(features);
    }
  }
}

// ---- Bad input ------------------------------------------------------------------------

TEST(BubbleDescriptorTest, RejectsBadOptions) {
  auto expect_invalid = [](BubbleDescriptorOptions options, const std::string& field) {
    absl::StatusOr<std::unique_ptr<BubbleDescriptor>> descriptor =
        BubbleDescriptor::Create(options);
    ASSERT_FALSE(descriptor.ok()) << field;
    EXPECT_EQ(descriptor.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(descriptor.status().message().find(field), std::string::npos) << descriptor.status();
  };
  BubbleDescriptorOptions options;
  options.focal_length_px = 0;
  expect_invalid(options, "focal_length_px");
  options.focal_length_px = -3;
  expect_invalid(options, "focal_length_px");
  options = {};
  options.reference_width = 0;
  expect_invalid(options, "reference_width");
  options = {};
  options.focal_length_px = 1e308;  // every frame would fail
  expect_invalid(options, "focal_length_px");
  options.focal_length_px = 0.09 * options.reference_width;
  expect_invalid(options, "focal_length_px");
  options = {};
  options.reference_width = 65537;
  expect_invalid(options, "reference_width");
  options = {};
  options.working_width = 4;
  expect_invalid(options, "working_width");
  options.working_width = 4097;
  expect_invalid(options, "working_width");
  options = {};
  options.val_lower = 300;
  expect_invalid(options, "val_lower");
  options = {};
  options.val_lower = 200;
  options.val_upper = 100;
  expect_invalid(options, "val_upper");
  options = {};
  options.sat_lower = -1;
  expect_invalid(options, "sat_lower");
}

// Every camera value the range admits builds a descriptor (the documented
// working widths once reached a filter bank of 359, over its limit of 255).
TEST(BubbleDescriptorTest, TheEdgesOfTheCameraRangesAreUsable) {
  for (int working_width : {16, 640, 4096}) {
    BubbleDescriptorOptions options;
    options.working_width = working_width;
    EXPECT_TRUE(BubbleDescriptor::Create(options).ok()) << working_width;
  }
  for (double widths : {0.1, 5.0}) {
    BubbleDescriptorOptions options;
    options.focal_length_px = widths * options.reference_width;
    absl::StatusOr<std::unique_ptr<BubbleDescriptor>> descriptor =
        BubbleDescriptor::Create(options);
    ASSERT_TRUE(descriptor.ok()) << widths << ": " << descriptor.status();
    cv::Mat frame(480, 640, CV_8UC3);
    cv::randu(frame, 0, 255);
    FrameFeatures features;
    EXPECT_TRUE((*descriptor)->Compute(frame, &features).ok()) << widths;
  }
}

TEST(BubbleDescriptorTest, RejectsBadFramesAndLeavesTheOutputAlone) {
  const auto descriptor = MakeDescriptor();
  ASSERT_NE(descriptor, nullptr);
  FrameFeatures features;
  features.value_mean = 42.0f;
  for (const cv::Mat& frame : {cv::Mat(), cv::Mat(10, 10, CV_8UC4), cv::Mat(10, 10, CV_8UC2),
                               cv::Mat(10, 10, CV_16UC3), cv::Mat(10, 10, CV_32FC3)}) {
    const absl::Status status = descriptor->Compute(frame, &features);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
    EXPECT_NE(status.message().find("frame"), std::string::npos) << status;
  }
  const cv::Mat frame = SyntheticFrame(40, 30, 2);
  EXPECT_EQ(
      descriptor->ComputeFromIlluminated(ToUnitFloat(SyntheticFrame(41, 30, 2)), frame, &features)
          .code(),
      absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(descriptor->ComputeFromIlluminated(frame, frame, &features).code(),
            absl::StatusCode::kInvalidArgument);  // 8-bit "illuminated"
  cv::Mat out_of_range = ToUnitFloat(frame) * 2.0;
  EXPECT_EQ(descriptor->ComputeFromIlluminated(out_of_range, frame, &features).code(),
            absl::StatusCode::kInvalidArgument);
  cv::Mat with_nan = ToUnitFloat(frame);
  with_nan.at<cv::Vec3f>(7, 9)[1] = std::nanf("");
  EXPECT_EQ(descriptor->ComputeFromIlluminated(with_nan, frame, &features).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(features.value_mean, 42.0f);
  EXPECT_TRUE(features.descriptor.empty());
}

}  // namespace
}  // namespace topos
