#include "bench/lib/synthetic_site.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "opencv2/imgproc.hpp"
#include "tests/support/test_data.h"

namespace topos::bench {
namespace {

SiteOptions SmallSite(LightingCondition condition, int frames = 60) {
  SiteOptions options;
  options.condition = condition;
  options.frames = frames;
  options.width = 160;
  options.height = 120;
  options.seed = 7;
  return options;
}

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

double MeanGrey(const cv::Mat& bgr) {
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  return cv::mean(grey)[0];
}

TEST(SyntheticSiteTest, SameSeedGivesIdenticalFrames) {
  for (LightingCondition c :
       {LightingCondition::kCloudy, LightingCondition::kSunny, LightingCondition::kNight}) {
    auto a = SyntheticSite::Create(SmallSite(c));
    auto b = SyntheticSite::Create(SmallSite(c));
    ASSERT_TRUE(a.ok()) << a.status();
    ASSERT_TRUE(b.ok()) << b.status();
    for (int i : {0, 17, 59}) {
      auto fa = a->Render(i);
      auto fb = b->Render(i);
      ASSERT_TRUE(fa.ok() && fb.ok());
      EXPECT_EQ(fa->type(), CV_8UC3);
      EXPECT_EQ(fa->cols, 160);
      EXPECT_EQ(fa->rows, 120);
      EXPECT_TRUE(SameBytes(*fa, *fb)) << LightingConditionName(c) << " frame " << i;
      // Rendering the same frame twice from one site is identical too.
      auto again = a->Render(i);
      ASSERT_TRUE(again.ok());
      EXPECT_TRUE(SameBytes(*fa, *again));
    }
  }
}

TEST(SyntheticSiteTest, DifferentSeedGivesDifferentSite) {
  SiteOptions other = SmallSite(LightingCondition::kCloudy);
  other.seed = 8;
  auto a = SyntheticSite::Create(SmallSite(LightingCondition::kCloudy));
  auto b = SyntheticSite::Create(other);
  ASSERT_TRUE(a.ok() && b.ok());
  auto fa = a->Render(10);
  auto fb = b->Render(10);
  ASSERT_TRUE(fa.ok() && fb.ok());
  EXPECT_FALSE(SameBytes(*fa, *fb));
}

TEST(SyntheticSiteTest, LabelsFollowTheRingRoute) {
  auto site = SyntheticSite::Create(SmallSite(LightingCondition::kCloudy, 200));
  ASSERT_TRUE(site.ok()) << site.status();
  ASSERT_EQ(site->frame_count(), 200);
  // The route: room_0, corridor_0_1, room_1, ..., room_5, corridor_0_5, room_0.
  const std::vector<std::string> expected = {"room_0", "corridor_0_1", "room_1", "corridor_1_2",
                                             "room_2", "corridor_2_3", "room_3", "corridor_3_4",
                                             "room_4", "corridor_4_5", "room_5", "corridor_0_5",
                                             "room_0"};
  std::vector<std::string> runs;
  for (const FrameLabel& l : site->labels()) {
    EXPECT_EQ(l.place_label, site->PlaceAt(l.x_m, l.y_m)) << "frame " << l.index;
    if (runs.empty() || runs.back() != l.place_label) runs.push_back(l.place_label);
  }
  EXPECT_EQ(runs, expected);
  // Every place of the plan is visited, and consecutive frames are close.
  EXPECT_EQ(std::set<std::string>(runs.begin(), runs.end()).size(), site->place_names().size());
  for (int i = 1; i < site->frame_count(); ++i) {
    const FrameLabel& a = site->labels()[i - 1];
    const FrameLabel& b = site->labels()[i];
    EXPECT_LT(std::hypot(b.x_m - a.x_m, b.y_m - a.y_m), 1.5) << "frame " << i;
  }
}

// Mean hue-saturation histogram of the frames taken inside one room.
cv::Mat RoomHistogram(const SyntheticSite& site, const std::string& room) {
  cv::Mat sum;
  int count = 0;
  for (const FrameLabel& l : site.labels()) {
    if (l.place_label != room) continue;
    cv::Mat frame = *site.Render(l.index), hsv, hist;
    cv::cvtColor(frame, hsv, cv::COLOR_BGR2HSV);
    const int channels[] = {0, 1};
    const int bins[] = {18, 4};
    const float hue_range[] = {0, 180}, sat_range[] = {0, 256};
    const float* ranges[] = {hue_range, sat_range};
    cv::calcHist(&hsv, 1, channels, cv::Mat(), hist, 2, bins, ranges);
    hist /= static_cast<double>(frame.total());
    if (sum.empty())
      sum = hist.clone();
    else
      sum += hist;
    ++count;
  }
  return count > 0 ? sum / count : sum;
}

TEST(SyntheticSiteTest, RoomsLookDifferentFromEachOther) {
  auto site = SyntheticSite::Create(SmallSite(LightingCondition::kCloudy, 120));
  ASSERT_TRUE(site.ok());
  std::vector<cv::Mat> hists;
  for (int k = 0; k < 6; ++k) {
    hists.push_back(RoomHistogram(*site, "room_" + std::to_string(k)));
    ASSERT_FALSE(hists.back().empty()) << "no frame in room_" << k;
  }
  // L1 distance of colour histograms (0 = identical, 2 = disjoint): every
  // pair of rooms is clearly apart.
  for (int a = 0; a < 6; ++a) {
    for (int b = a + 1; b < 6; ++b) {
      EXPECT_GT(cv::norm(hists[a], hists[b], cv::NORM_L1), 0.4) << "room_" << a << " vs room_" << b;
    }
  }
}

TEST(SyntheticSiteTest, ConditionsDifferInBrightnessAsIntended) {
  auto cloudy = SyntheticSite::Create(SmallSite(LightingCondition::kCloudy));
  auto sunny = SyntheticSite::Create(SmallSite(LightingCondition::kSunny));
  auto night = SyntheticSite::Create(SmallSite(LightingCondition::kNight));
  ASSERT_TRUE(cloudy.ok() && sunny.ok() && night.ok());
  double cloudy_mean = 0, night_mean = 0;
  double cloudy_clipped = 0, sunny_clipped = 0;
  double cloudy_spread = 0, sunny_spread = 0;
  for (int i = 0; i < 60; i += 5) {
    cv::Mat c = *cloudy->Render(i), s = *sunny->Render(i), n = *night->Render(i);
    cloudy_mean += MeanGrey(c);
    night_mean += MeanGrey(n);
    cv::Mat cg, sg, cmask, smask;
    cv::cvtColor(c, cg, cv::COLOR_BGR2GRAY);
    cv::cvtColor(s, sg, cv::COLOR_BGR2GRAY);
    cloudy_clipped += cv::countNonZero(cg >= 250) / static_cast<double>(cg.total());
    sunny_clipped += cv::countNonZero(sg >= 250) / static_cast<double>(sg.total());
    cv::Scalar mean, stddev;
    cv::meanStdDev(cg, mean, stddev);
    cloudy_spread += stddev[0];
    cv::meanStdDev(sg, mean, stddev);
    sunny_spread += stddev[0];
  }
  // Night: low exposure, much darker than cloudy.
  EXPECT_LT(night_mean, 0.5 * cloudy_mean);
  // Sunny: over-exposed regions and stronger bright/dark contrast.
  // (sums over 12 frames; the clipped figures are fractions of pixels)
  EXPECT_GT(sunny_clipped, 0.03 * 12);
  EXPECT_GT(sunny_clipped, 10 * cloudy_clipped);
  EXPECT_GT(sunny_spread, 1.15 * cloudy_spread);
  std::printf(
      "per frame: clipped cloudy %.4f sunny %.4f; grey stddev cloudy %.1f sunny %.1f; "
      "mean grey cloudy %.1f night %.1f\n",
      cloudy_clipped / 12, sunny_clipped / 12, cloudy_spread / 12, sunny_spread / 12,
      cloudy_mean / 12, night_mean / 12);
}

TEST(SyntheticSiteTest, NightHasSensorNoise) {
  auto night = SyntheticSite::Create(SmallSite(LightingCondition::kNight));
  ASSERT_TRUE(night.ok());
  cv::Mat a = *night->Render(3), b = *night->Render(4);
  // Noise makes neighbouring pixels of flat regions differ: the frame's
  // high-frequency energy is well above the cloudy frame's.
  auto cloudy = SyntheticSite::Create(SmallSite(LightingCondition::kCloudy));
  cv::Mat c = *cloudy->Render(3);
  auto roughness = [](const cv::Mat& bgr) {
    cv::Mat grey, lap;
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    cv::Laplacian(grey, lap, CV_32F);
    return cv::mean(cv::abs(lap))[0];
  };
  EXPECT_GT(roughness(a), 1.5 * roughness(c) * MeanGrey(a) / MeanGrey(c));
  EXPECT_FALSE(SameBytes(a, b));
}

// SiteOptions::exposure: a night camera with automatic exposure. At 1.6 the
// night walk is about as bright as the cloudy one (what scripts/demo.sh
// renders), and the gain has amplified the sensor noise with the signal.
TEST(SyntheticSiteTest, ExposureBrightensTheNightWithItsNoise) {
  SiteOptions bright = SmallSite(LightingCondition::kNight);
  bright.exposure = 1.6;
  auto night = SyntheticSite::Create(SmallSite(LightingCondition::kNight));
  auto exposed = SyntheticSite::Create(bright);
  auto cloudy = SyntheticSite::Create(SmallSite(LightingCondition::kCloudy));
  ASSERT_TRUE(night.ok() && exposed.ok() && cloudy.ok());
  double night_mean = 0, exposed_mean = 0, cloudy_mean = 0;
  for (int i = 0; i < 60; i += 5) {
    night_mean += MeanGrey(*night->Render(i));
    exposed_mean += MeanGrey(*exposed->Render(i));
    cloudy_mean += MeanGrey(*cloudy->Render(i));
  }
  EXPECT_GT(exposed_mean, 2.5 * night_mean);
  EXPECT_NEAR(exposed_mean / cloudy_mean, 1.0, 0.15);
  // Noise: a pixel's distance from its 3x3 median is mostly sensor noise
  // on the site's flat walls; it grows with the gain.
  auto noise_spread = [](const cv::Mat& frame) {
    cv::Mat grey, smooth, diff;
    cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
    cv::medianBlur(grey, smooth, 3);
    cv::absdiff(grey, smooth, diff);
    return cv::mean(diff)[0];
  };
  EXPECT_GT(noise_spread(*exposed->Render(10)), 2.0 * noise_spread(*night->Render(10)));
  std::printf("mean grey: night %.1f, night at exposure 1.6 %.1f, cloudy %.1f\n", night_mean / 12,
              exposed_mean / 12, cloudy_mean / 12);
  // The default (0) is the condition's own exposure; bad values are refused.
  bright.exposure = -1;
  EXPECT_NE(SyntheticSite::Create(bright).status().message().find("exposure"), std::string::npos);
  bright.exposure = 11;
  EXPECT_FALSE(SyntheticSite::Create(bright).ok());
}

// A lateral offset moves every frame sideways by exactly that much (the
// walking sway is the same function of the route position), keeps the
// heading and the route position, and changes the view.
TEST(SyntheticSiteTest, LateralOffsetWalksAParallelLine) {
  SiteOptions centre = SmallSite(LightingCondition::kCloudy);
  SiteOptions left = centre;
  left.lateral_offset_m = 0.5;
  auto a = SyntheticSite::Create(centre);
  auto b = SyntheticSite::Create(left);
  ASSERT_TRUE(a.ok() && b.ok());
  int same_place = 0;
  for (int i = 0; i < a->frame_count(); ++i) {
    const FrameLabel& p = a->labels()[i];
    const FrameLabel& q = b->labels()[i];
    EXPECT_NEAR(std::hypot(q.x_m - p.x_m, q.y_m - p.y_m), 0.5, 1e-9) << i;
    EXPECT_DOUBLE_EQ(q.heading_rad, p.heading_rad) << i;
    same_place += p.place_label == q.place_label;
  }
  EXPECT_GE(same_place, a->frame_count() * 9 / 10);  // only door crossings may differ
  auto fa = a->Render(30);
  auto fb = b->Render(30);
  ASSERT_TRUE(fa.ok() && fb.ok());
  EXPECT_FALSE(SameBytes(*fa, *fb));
  left.lateral_offset_m = 0.8;  // 0.2 m from a corridor wall
  EXPECT_FALSE(SyntheticSite::Create(left).ok());
}

TEST(SyntheticSiteTest, RejectsBadOptionsAndIndices) {
  SiteOptions bad = SmallSite(LightingCondition::kCloudy);
  bad.width = 0;
  EXPECT_EQ(SyntheticSite::Create(bad).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(SyntheticSite::Create(bad).status().message().find("width"), std::string::npos);
  bad = SmallSite(LightingCondition::kCloudy);
  bad.frames = 0;
  EXPECT_NE(SyntheticSite::Create(bad).status().message().find("frames"), std::string::npos);
  bad = SmallSite(LightingCondition::kCloudy);
  bad.eye_height_m = 3.0;
  EXPECT_NE(SyntheticSite::Create(bad).status().message().find("eye_height_m"), std::string::npos);
  bad = SmallSite(LightingCondition::kCloudy);
  bad.focal_px = -1;
  EXPECT_NE(SyntheticSite::Create(bad).status().message().find("focal_px"), std::string::npos);
  EXPECT_FALSE(ParseLightingCondition("foggy").ok());
  EXPECT_EQ(*ParseLightingCondition("night"), LightingCondition::kNight);
  auto site = SyntheticSite::Create(SmallSite(LightingCondition::kCloudy, 5));
  ASSERT_TRUE(site.ok());
  EXPECT_EQ(site->Render(5).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(site->Render(-1).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SyntheticSiteTest, WritesFramesAndLabels) {
  testing::ScratchDir scratch;
  auto site = SyntheticSite::Create(SmallSite(LightingCondition::kSunny, 4));
  ASSERT_TRUE(site.ok());
  const std::string out = (scratch.path() / "seq").string();
  ASSERT_TRUE(WriteSiteSequence(*site, out).ok());
  EXPECT_EQ(testing::ListImages(out).size(), 4u);
  std::ifstream csv(scratch.path() / "seq" / "labels.csv");
  std::string header, first;
  std::getline(csv, header);
  std::getline(csv, first);
  EXPECT_EQ(header, "frame,index,place_label,x,y,heading");
  EXPECT_EQ(first.rfind("frame_00000.png,0,room_0,", 0), 0u) << first;
}

// The evaluation suite's pairs (bench/suite/issue9.suite) and EVALUATION.md's
// figures were measured on topos-sim's default rendering: options added
// later (such as exposure) must leave it byte for byte as it was. FNV-1a 64
// digests of three full-size frames per condition of seed 1, taken before
// the exposure option existed (Debian 12's compiler and libm).
uint64_t Fnv1a(const cv::Mat& frame) {
  uint64_t h = 1469598103934665603ull;
  for (int r = 0; r < frame.rows; ++r) {
    const uint8_t* row = frame.ptr<uint8_t>(r);
    for (size_t i = 0; i < frame.cols * frame.elemSize(); ++i) {
      h = (h ^ row[i]) * 1099511628211ull;
    }
  }
  return h;
}

TEST(SyntheticSiteTest, DefaultRenderingIsUnchanged) {
  struct Case {
    LightingCondition condition;
    double lateral_offset_m;
    uint64_t digests[3];  // frames 0, 99, 199
  };
  const Case cases[] = {
      {LightingCondition::kCloudy,
       -0.25,
       {0xd6a6303522a6c60ull, 0xd4ba285ef07a9036ull, 0x9bef8fbca0888356ull}},
      {LightingCondition::kSunny,
       0.25,
       {0xe1e2a5c04cbe224ull, 0xbac972484e38478cull, 0x8fc9bb3606d3340full}},
      {LightingCondition::kNight,
       0.45,
       {0x738d27e0d046ef48ull, 0x7a619974e26fe478ull, 0xfd09d827c9cf543eull}},
  };
  for (const Case& c : cases) {
    SiteOptions options;
    options.condition = c.condition;
    options.lateral_offset_m = c.lateral_offset_m;
    auto site = SyntheticSite::Create(options);
    ASSERT_TRUE(site.ok()) << site.status();
    const int frames[] = {0, 99, 199};
    for (int k = 0; k < 3; ++k) {
      auto frame = site->Render(frames[k]);
      ASSERT_TRUE(frame.ok()) << frame.status();
      EXPECT_EQ(Fnv1a(*frame), c.digests[k])
          << LightingConditionName(c.condition) << " frame " << frames[k] << ": 0x" << std::hex
          << Fnv1a(*frame) << "ull";
    }
  }
}

}  // namespace
}  // namespace topos::bench
