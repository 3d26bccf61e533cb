#include "core/place_detector.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "core/bubble_descriptor.h"
#include "core/chi_square.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "tests/support/test_data.h"
#include "topos/v1/detector_state.pb.h"

namespace topos {
namespace {

using ::testing::ElementsAreArray;
using ::testing::HasSubstr;

// ---- Synthetic streams ----------------------------------------------------
//
// A "scene" is a random base descriptor with values in [1, 3]; its frames are
// the base times (1 + N(0, 0.005)). Two frames of one scene have χ² ≈ 0.03
// on the intensity block (far below τ_κ = 0.8); frames of different scenes
// have χ² ≈ 80. "Noise" frames are each a fresh scene, incoherent with
// everything. Dark frames are uninformative.

class StreamBuilder {
 public:
  explicit StreamBuilder(uint32_t seed) : rng_(seed) {}

  StreamBuilder& Scene(int scene, int count) {
    for (int i = 0; i < count; ++i) frames_.push_back(Jitter(Base(scene)));
    return *this;
  }
  StreamBuilder& Noise(int count) {
    for (int i = 0; i < count; ++i) frames_.push_back(Jitter(Base(1000 + next_noise_++)));
    return *this;
  }
  StreamBuilder& Dark(int count) {
    for (int i = 0; i < count; ++i) {
      FrameFeatures f = Jitter(Base(999));
      f.value_mean = 0.02f;
      f.value_variance = 0.001f;
      frames_.push_back(f);
    }
    return *this;
  }
  std::vector<FrameFeatures> Build() const { return frames_; }

 private:
  const std::vector<float>& Base(int scene) {
    auto it = bases_.find(scene);
    if (it != bases_.end()) return it->second;
    std::uniform_real_distribution<float> value(1.0f, 3.0f);
    std::vector<float> base(kBubbleDescriptorLength);
    for (float& v : base) v = value(rng_);
    return bases_.emplace(scene, std::move(base)).first->second;
  }
  FrameFeatures Jitter(const std::vector<float>& base) {
    std::normal_distribution<float> noise(0.0f, 0.005f);
    FrameFeatures f;
    f.descriptor = base;
    for (float& v : f.descriptor) v *= 1.0f + noise(rng_);
    f.value_mean = 0.5f;
    f.value_variance = 0.05f;
    f.has_hue = true;
    return f;
  }

  std::mt19937 rng_;
  std::map<int, std::vector<float>> bases_;
  std::vector<FrameFeatures> frames_;
  int next_noise_ = 0;
};

std::vector<uint64_t> Ids(int begin, int end) {
  std::vector<uint64_t> ids(end - begin);
  std::iota(ids.begin(), ids.end(), static_cast<uint64_t>(begin));
  return ids;
}

template <typename... Ranges>
std::vector<uint64_t> Concat(Ranges... ranges) {
  std::vector<uint64_t> out;
  (out.insert(out.end(), ranges.begin(), ranges.end()), ...);
  return out;
}

struct RunOutput {
  std::vector<FrameResult> frames;
  FinishResult finish;
  // Every place emitted, in order (from Push and from Finish).
  std::vector<DetectedPlace> places;
};

PlaceDetector MakeDetector(const PlaceDetectorOptions& options = {}) {
  absl::StatusOr<PlaceDetector> d = PlaceDetector::Create(options);
  EXPECT_TRUE(d.ok()) << d.status();
  return *std::move(d);
}

RunOutput RunStream(const std::vector<FrameFeatures>& frames,
                    const PlaceDetectorOptions& options = {}) {
  PlaceDetector detector = MakeDetector(options);
  RunOutput out;
  for (size_t i = 0; i < frames.size(); ++i) {
    absl::StatusOr<FrameResult> r = detector.Push(i, frames[i]);
    EXPECT_TRUE(r.ok()) << r.status();
    if (r->closed_place) out.places.push_back(*r->closed_place);
    out.frames.push_back(*std::move(r));
  }
  out.finish = detector.Finish();
  if (out.finish.closed_place) out.places.push_back(*out.finish.closed_place);
  return out;
}

void ExpectSamePlace(const DetectedPlace& a, const DetectedPlace& b) {
  EXPECT_EQ(a.frame_ids, b.frame_ids);
  EXPECT_EQ(a.descriptors, b.descriptors);
  EXPECT_EQ(a.mean, b.mean);
  ASSERT_EQ(a.subplaces.size(), b.subplaces.size());
  for (size_t i = 0; i < a.subplaces.size(); ++i) {
    EXPECT_EQ(a.subplaces[i].members, b.subplaces[i].members);
    EXPECT_EQ(a.subplaces[i].mean, b.subplaces[i].mean);
  }
}

void ExpectSameResult(const FrameResult& a, const FrameResult& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.informative, b.informative);
  EXPECT_EQ(a.intensity_distance, b.intensity_distance);
  EXPECT_EQ(a.hue_distance, b.hue_distance);
  EXPECT_EQ(a.hue_compared, b.hue_compared);
  EXPECT_EQ(a.window_open, b.window_open);
  EXPECT_EQ(a.window_close, b.window_close);
  EXPECT_EQ(a.discarded_place_frames, b.discarded_place_frames);
  ASSERT_EQ(a.closed_place.has_value(), b.closed_place.has_value());
  if (a.closed_place) ExpectSamePlace(*a.closed_place, *b.closed_place);
}

void ExpectSameFinish(const FinishResult& a, const FinishResult& b) {
  EXPECT_EQ(a.discarded_place_frames, b.discarded_place_frames);
  EXPECT_EQ(a.dropped_window_frames, b.dropped_window_frames);
  ASSERT_EQ(a.closed_place.has_value(), b.closed_place.has_value());
  if (a.closed_place) ExpectSamePlace(*a.closed_place, *b.closed_place);
}

// ---- χ² --------------------------------------------------------------------

TEST(ChiSquareTest, HandValues) {
  std::vector<float> x = {1, 0, 2};
  std::vector<float> y = {3, 0, 2};
  EXPECT_NEAR(ChiSquareDistance(x, y, 1e-6), 4.0 / (4.0 + 1e-6), 1e-12);
  EXPECT_EQ(ChiSquareDistance(x, x), 0.0);
  // Values near zero cannot blow up: each term is at most (x−y)²/ε.
  std::vector<float> tiny = {1e-30f};
  std::vector<float> zero = {0.0f};
  EXPECT_TRUE(std::isfinite(ChiSquareDistance(tiny, zero, 1e-6)));
  EXPECT_LT(ChiSquareDistance(tiny, zero, 1e-6), 1e-50);
}

// ---- Options ---------------------------------------------------------------

TEST(PlaceDetectorOptionsTest, DefaultsAreTheLaunchFiles) {
  PlaceDetectorOptions o;
  EXPECT_EQ(o.min_window_length, 3);
  EXPECT_EQ(o.window_close_length, 1);
  EXPECT_EQ(o.min_place_frames, 15);
  EXPECT_EQ(o.intensity_coherency_threshold, 0.8);
  EXPECT_EQ(o.hue_coherency_threshold, 0.5);
  EXPECT_EQ(o.min_value_mean, 0.1);
  EXPECT_EQ(o.min_value_variance, 0.01);
  EXPECT_EQ(o.max_outlier_cluster_size, 5);
  EXPECT_EQ(o.chi_square_epsilon, 1e-6);
  EXPECT_TRUE(o.Validate().ok());
}

TEST(PlaceDetectorOptionsTest, ValidateNamesTheField) {
  struct Case {
    void (*mutate)(PlaceDetectorOptions&);
    const char* field;
  };
  const Case cases[] = {
      {[](PlaceDetectorOptions& o) { o.min_window_length = -1; }, "min_window_length"},
      {[](PlaceDetectorOptions& o) { o.window_close_length = -1; }, "window_close_length"},
      {[](PlaceDetectorOptions& o) { o.min_place_frames = 0; }, "min_place_frames"},
      {[](PlaceDetectorOptions& o) { o.intensity_coherency_threshold = -0.1; },
       "intensity_coherency_threshold"},
      {[](PlaceDetectorOptions& o) {
         o.intensity_coherency_threshold = std::numeric_limits<double>::quiet_NaN();
       },
       "intensity_coherency_threshold"},
      {[](PlaceDetectorOptions& o) { o.hue_coherency_threshold = INFINITY; },
       "hue_coherency_threshold"},
      {[](PlaceDetectorOptions& o) { o.min_value_mean = std::numeric_limits<double>::quiet_NaN(); },
       "min_value_mean"},
      {[](PlaceDetectorOptions& o) { o.min_value_variance = -INFINITY; }, "min_value_variance"},
      {[](PlaceDetectorOptions& o) { o.max_outlier_cluster_size = -2; },
       "max_outlier_cluster_size"},
      {[](PlaceDetectorOptions& o) { o.chi_square_epsilon = 0; }, "chi_square_epsilon"},
  };
  for (const Case& c : cases) {
    PlaceDetectorOptions o;
    c.mutate(o);
    absl::Status s = o.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.field;
    EXPECT_THAT(std::string(s.message()), HasSubstr(c.field));
    EXPECT_FALSE(PlaceDetector::Create(o).ok());
  }
}

// ---- Synthetic streams with exactly known places ----------------------------

TEST(PlaceDetectorTest, TwoScenesSeparatedByATransition) {
  // A: 0..19, noise 20..24, B: 25..44. Frame 25 is incoherent with the last
  // noise frame, so it extends the window; 26 waits in the reservoir; 27
  // closes the valid window (25 − 20 >= 3) and starts B with 26, 27.
  RunOutput out = RunStream(StreamBuilder(1).Scene(0, 20).Noise(5).Scene(1, 20).Build());
  ASSERT_EQ(out.places.size(), 2u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(0, 20));
  EXPECT_EQ(out.places[1].frame_ids, Ids(26, 45));
  EXPECT_EQ(out.frames[0].status, FrameStatus::kFirst);
  EXPECT_EQ(out.frames[1].status, FrameStatus::kCoherent);
  EXPECT_EQ(out.frames[20].status, FrameStatus::kIncoherent);
  EXPECT_EQ(out.frames[25].status, FrameStatus::kIncoherent);
  EXPECT_TRUE(out.frames[26].window_open);
  EXPECT_EQ(out.frames[27].window_close, WindowClose::kValid);
  EXPECT_FALSE(out.frames[27].window_open);
  ASSERT_TRUE(out.frames[27].closed_place.has_value());
  EXPECT_FALSE(out.finish.closed_place->frame_ids.empty());
  EXPECT_EQ(out.finish.dropped_window_frames, 0);
  // κ values are reported and on the expected scales.
  EXPECT_LT(out.frames[5].intensity_distance, 0.2);
  EXPECT_GT(out.frames[20].intensity_distance, 10.0);
  EXPECT_TRUE(out.frames[5].hue_compared);
  EXPECT_GT(out.frames[5].hue_distance, 0.0);
  // The place's descriptors, mean and subplaces.
  const DetectedPlace& a = out.places[0];
  ASSERT_EQ(a.descriptors.size(), 20u);
  ASSERT_EQ(a.mean.size(), static_cast<size_t>(kBubbleDescriptorLength));
  double sum = 0;
  for (const auto& d : a.descriptors) sum += d[3];
  EXPECT_NEAR(a.mean[3], sum / 20, 1e-5);
  ASSERT_FALSE(a.subplaces.empty());
  for (const Subplace& s : a.subplaces) {
    EXPECT_TRUE(std::is_sorted(s.members.begin(), s.members.end()));
    EXPECT_GT(s.members.size(), 5u);
  }
}

TEST(PlaceDetectorTest, NoisyWindowFramesReturnToThePlace) {
  // One noise frame (20) makes 20 and 21 incoherent: a window of span 1 < τ_w,
  // so it is noise, and all its frames go back into the place in order.
  RunOutput out = RunStream(StreamBuilder(2).Scene(0, 20).Noise(1).Scene(0, 20).Build());
  ASSERT_EQ(out.places.size(), 1u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(0, 41));
  EXPECT_EQ(out.frames[23].window_close, WindowClose::kNoisy);
}

TEST(PlaceDetectorTest, UninformativeFramesAreNeverMembers) {
  // Dark frames inside a scene: a short (noisy) window; the place continues
  // without them.
  RunOutput out = RunStream(StreamBuilder(3).Scene(0, 20).Dark(2).Scene(0, 20).Build());
  ASSERT_EQ(out.places.size(), 1u);
  EXPECT_EQ(out.places[0].frame_ids, Concat(Ids(0, 20), Ids(22, 42)));
  EXPECT_EQ(out.frames[20].status, FrameStatus::kUninformative);
  EXPECT_FALSE(out.frames[20].informative);
  // A long dark stretch between two scenes is a valid window.
  RunOutput split = RunStream(StreamBuilder(4).Scene(0, 20).Dark(5).Scene(1, 20).Build());
  ASSERT_EQ(split.places.size(), 2u);
  EXPECT_EQ(split.places[0].frame_ids, Ids(0, 20));
  EXPECT_EQ(split.places[1].frame_ids, Ids(26, 45));
}

TEST(PlaceDetectorTest, DarkFramesDoNotResetTheCoherencyReference) {
  // The frame after a dark stretch is compared with the last informative
  // frame: same scene -> coherent, so the window (span 4 >= τ_w) closes on
  // the second frame after it and the place restarts with both.
  RunOutput out = RunStream(StreamBuilder(5).Scene(0, 20).Dark(5).Scene(0, 20).Build());
  EXPECT_EQ(out.frames[25].status, FrameStatus::kCoherent);
  ASSERT_EQ(out.places.size(), 2u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(0, 20));
  EXPECT_EQ(out.places[1].frame_ids, Ids(25, 45));
}

TEST(PlaceDetectorTest, ShortPlaceIsDiscardedAndCounted) {
  // A 0..19 | noise 20..24 | B 25..34 | noise 35..39 | C 40..59. B keeps
  // 26..34 (9 frames < τ_p), discarded when the second window closes at 42.
  RunOutput out =
      RunStream(StreamBuilder(6).Scene(0, 20).Noise(5).Scene(1, 10).Noise(5).Scene(2, 20).Build());
  ASSERT_EQ(out.places.size(), 2u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(0, 20));
  EXPECT_EQ(out.places[1].frame_ids, Ids(41, 60));
  EXPECT_EQ(out.frames[42].window_close, WindowClose::kValid);
  EXPECT_FALSE(out.frames[42].closed_place.has_value());
  EXPECT_EQ(out.frames[42].discarded_place_frames, 9);
}

TEST(PlaceDetectorTest, CoherentFramesInsideAWindowAreKept) {
  // τ_n = 2, τ_w = 10: A 0..19, noise 20, A 21..23, noise 24, A 25..47.
  // 21 and 25 are incoherent (after noise); 22, 23 sit in the reservoir when
  // 24 extends the window — the original cleared them here. The window's
  // span 25 − 20 = 5 < 10 is noise, so every frame returns to the place.
  PlaceDetectorOptions options;
  options.window_close_length = 2;
  options.min_window_length = 10;
  std::vector<FrameFeatures> frames =
      StreamBuilder(7).Scene(0, 20).Noise(1).Scene(0, 3).Noise(1).Scene(0, 23).Build();
  RunOutput out = RunStream(frames, options);
  ASSERT_EQ(out.places.size(), 1u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(0, 48));
  EXPECT_EQ(out.frames[28].window_close, WindowClose::kNoisy);

  // With τ_w = 3 the same window is valid: 20..25 (with 22, 23) are the
  // transition, and the next place starts with the reservoir 26, 27.
  options.min_window_length = 3;
  RunOutput valid = RunStream(frames, options);
  ASSERT_EQ(valid.places.size(), 2u);
  EXPECT_EQ(valid.places[0].frame_ids, Ids(0, 20));
  EXPECT_EQ(valid.places[1].frame_ids, Ids(26, 48));
}

TEST(PlaceDetectorTest, IncoherentFrameRightAfterTheGraceExtendsTheWindow) {
  // τ_n = 1: A 0..19, noise 20..23, A 24 (incoherent), A 25 (reservoir),
  // noise 26 (incoherent, k − W.end = 2 = τ_n + 1). The original closed and
  // reopened the window here; it extends it, and B follows.
  RunOutput out =
      RunStream(StreamBuilder(8).Scene(0, 20).Noise(4).Scene(0, 2).Noise(1).Scene(1, 20).Build());
  EXPECT_EQ(out.frames[26].status, FrameStatus::kIncoherent);
  EXPECT_EQ(out.frames[26].window_close, WindowClose::kNone);
  EXPECT_TRUE(out.frames[26].window_open);
  ASSERT_EQ(out.places.size(), 2u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(0, 20));
  // 27 is incoherent (B after noise), 28 reservoir, 29 closes.
  EXPECT_EQ(out.places[1].frame_ids, Ids(28, 47));
  for (const DetectedPlace& p : out.places) {
    for (uint64_t id : {20, 21, 22, 23, 26}) {
      EXPECT_FALSE(std::count(p.frame_ids.begin(), p.frame_ids.end(), id));
    }
  }
}

TEST(PlaceDetectorTest, ReservoirJoinsTheWindowOnAnUninformativeFrame) {
  // A 0..19, noise 20..23, B 24 (incoherent), B 25 (reservoir), dark 26
  // (extends the window; 25 joins it), B 27 (reservoir), B 28 closes the
  // valid window. The original kept 25 in R and started B with it.
  RunOutput out =
      RunStream(StreamBuilder(20).Scene(0, 20).Noise(4).Scene(1, 2).Dark(1).Scene(1, 20).Build());
  EXPECT_EQ(out.frames[26].status, FrameStatus::kUninformative);
  EXPECT_EQ(out.frames[27].status, FrameStatus::kCoherent);
  EXPECT_EQ(out.frames[28].window_close, WindowClose::kValid);
  ASSERT_EQ(out.places.size(), 2u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(0, 20));
  EXPECT_EQ(out.places[1].frame_ids, Ids(27, 47));
}

TEST(PlaceDetectorTest, FirstFrameInsideAWindow) {
  // Dark 0..2 open a window; frame 3 (FIRST) waits in the reservoir; 4
  // closes the window (span 2 < τ_w: noisy) and the place is 3..22.
  RunOutput out = RunStream(StreamBuilder(9).Dark(3).Scene(0, 20).Build());
  EXPECT_EQ(out.frames[3].status, FrameStatus::kFirst);
  ASSERT_EQ(out.places.size(), 1u);
  EXPECT_EQ(out.places[0].frame_ids, Ids(3, 23));
  // A long dark start (valid window) gives the same place.
  RunOutput long_dark = RunStream(StreamBuilder(9).Dark(6).Scene(0, 20).Build());
  ASSERT_EQ(long_dark.places.size(), 1u);
  EXPECT_EQ(long_dark.places[0].frame_ids, Ids(6, 26));
}

TEST(PlaceDetectorTest, FinishDropsAnOpenWindowAndResets) {
  PlaceDetector detector = MakeDetector();
  std::vector<FrameFeatures> frames = StreamBuilder(10).Scene(0, 20).Noise(3).Build();
  for (size_t i = 0; i < frames.size(); ++i) ASSERT_TRUE(detector.Push(100 + i, frames[i]).ok());
  EXPECT_TRUE(detector.window_open());
  FinishResult finish = detector.Finish();
  ASSERT_TRUE(finish.closed_place.has_value());
  EXPECT_EQ(finish.closed_place->frame_ids, Ids(100, 120));
  EXPECT_EQ(finish.dropped_window_frames, 3);
  // A fresh stream: ids may restart, the first frame is FIRST again.
  EXPECT_EQ(detector.frames_accepted(), 0u);
  absl::StatusOr<FrameResult> r = detector.Push(0, frames[0]);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->status, FrameStatus::kFirst);
  // A last place below τ_p is discarded and counted.
  PlaceDetector short_stream = MakeDetector();
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(short_stream.Push(i, frames[i]).ok());
  FinishResult short_finish = short_stream.Finish();
  EXPECT_FALSE(short_finish.closed_place.has_value());
  EXPECT_EQ(short_finish.discarded_place_frames, 5);
}

TEST(PlaceDetectorTest, HueTestSkippedWithoutHue) {
  // Same intensity, very different hue blocks.
  std::vector<FrameFeatures> frames = StreamBuilder(11).Scene(0, 2).Build();
  for (int k = kHueBlockBegin; k < kBubbleDescriptorLength; ++k) frames[1].descriptor[k] *= 3.0f;
  RunOutput with_hue = RunStream(frames);
  EXPECT_EQ(with_hue.frames[1].status, FrameStatus::kIncoherent);
  EXPECT_TRUE(with_hue.frames[1].hue_compared);
  EXPECT_GT(with_hue.frames[1].hue_distance, 0.5);
  frames[1].has_hue = false;
  RunOutput without = RunStream(frames);
  EXPECT_EQ(without.frames[1].status, FrameStatus::kCoherent);
  EXPECT_FALSE(without.frames[1].hue_compared);
  EXPECT_EQ(without.frames[1].hue_distance, 0.0);
  // Either frame lacking hue skips the test.
  frames[1].has_hue = true;
  frames[0].has_hue = false;
  EXPECT_EQ(RunStream(frames).frames[1].status, FrameStatus::kCoherent);
}

TEST(PlaceDetectorTest, ThresholdsAreHonoured) {
  // With τ_κ = 0 every second frame of a scene is incoherent; with a huge τ_κ
  // and τ_κHue the noise is coherent and the whole stream is one place.
  std::vector<FrameFeatures> frames = StreamBuilder(12).Scene(0, 20).Noise(5).Scene(1, 20).Build();
  PlaceDetectorOptions strict;
  strict.intensity_coherency_threshold = 0.0;
  RunOutput s = RunStream(frames, strict);
  for (size_t i = 1; i < frames.size(); ++i)
    EXPECT_EQ(s.frames[i].status, FrameStatus::kIncoherent);
  EXPECT_TRUE(s.places.empty());
  PlaceDetectorOptions lax;
  lax.intensity_coherency_threshold = 1e9;
  lax.hue_coherency_threshold = 1e9;
  RunOutput l = RunStream(frames, lax);
  ASSERT_EQ(l.places.size(), 1u);
  EXPECT_EQ(l.places[0].frame_ids, Ids(0, 45));
  // τ_p = 1 keeps even tiny places.
  PlaceDetectorOptions tiny;
  tiny.min_place_frames = 1;
  RunOutput t = RunStream(StreamBuilder(13).Scene(0, 3).Noise(5).Scene(1, 3).Build(), tiny);
  ASSERT_EQ(t.places.size(), 2u);
  EXPECT_EQ(t.places[0].frame_ids, Ids(0, 3));
  EXPECT_EQ(t.places[1].frame_ids, Ids(9, 11));
}

TEST(PlaceDetectorTest, FrameIdsMayHaveGapsButMustIncrease) {
  std::vector<FrameFeatures> frames = StreamBuilder(14).Scene(0, 3).Build();
  PlaceDetector detector = MakeDetector();
  ASSERT_TRUE(detector.Push(10, frames[0]).ok());
  ASSERT_TRUE(detector.Push(50, frames[1]).ok());
  for (uint64_t bad : {50u, 49u, 0u}) {
    absl::StatusOr<FrameResult> r = detector.Push(bad, frames[2]);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(r.status().message()), HasSubstr("frame_id"));
  }
  EXPECT_TRUE(detector.Push(51, frames[2]).ok());
}

TEST(PlaceDetectorTest, BadFramesAreRefusedAndChangeNothing) {
  std::vector<FrameFeatures> frames =
      StreamBuilder(15).Scene(0, 20).Noise(4).Scene(1, 20).Dark(2).Scene(1, 5).Build();
  RunOutput reference = RunStream(frames);

  struct Bad {
    FrameFeatures features;
    const char* field;
  };
  std::vector<Bad> bad;
  FrameFeatures f = frames[0];
  f.descriptor.resize(599);
  bad.push_back({f, "descriptor has 599"});
  f = frames[0];
  f.descriptor[17] = std::numeric_limits<float>::quiet_NaN();
  bad.push_back({f, "descriptor[17]"});
  f = frames[0];
  f.descriptor[520] = std::numeric_limits<float>::infinity();
  bad.push_back({f, "descriptor[520]"});
  f = frames[0];
  f.descriptor[3] = -0.5f;
  bad.push_back({f, "descriptor[3]"});
  f = frames[0];
  f.value_mean = std::numeric_limits<float>::quiet_NaN();
  bad.push_back({f, "value_mean"});
  f = frames[0];
  f.value_variance = std::numeric_limits<float>::infinity();
  bad.push_back({f, "value_variance"});
  f = frames[0];
  f.descriptor.clear();
  bad.push_back({f, "descriptor has 0"});

  // Interleave a bad frame before every good one; ids of bad frames are
  // fresh (so only the content is at fault), good ids match the reference.
  PlaceDetector detector = MakeDetector();
  std::vector<FrameResult> results;
  std::vector<DetectedPlace> places;
  for (size_t i = 0; i < frames.size(); ++i) {
    const Bad& b = bad[i % bad.size()];
    absl::StatusOr<FrameResult> refused = detector.Push(i, b.features);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(refused.status().message()), HasSubstr(b.field));
    absl::StatusOr<FrameResult> r = detector.Push(i, frames[i]);
    ASSERT_TRUE(r.ok()) << r.status();
    ExpectSameResult(*r, reference.frames[i]);
  }
  ExpectSameFinish(detector.Finish(), reference.finish);
}

// ---- Serialisation ------------------------------------------------------------

std::vector<FrameFeatures> RichStream() {
  return StreamBuilder(16)
      .Dark(2)
      .Scene(0, 18)
      .Noise(1)
      .Scene(0, 6)
      .Noise(5)
      .Scene(1, 8)
      .Noise(4)
      .Scene(2, 25)
      .Dark(3)
      .Scene(2, 4)
      .Noise(2)
      .Build();
}

TEST(PlaceDetectorStateTest, SplitAnywhereGivesTheSameOutputs) {
  const std::vector<FrameFeatures> frames = RichStream();
  // The defaults, and a longer grace with shorter windows and tiny places
  // (reservoirs of two frames, more windows and places at the splits).
  PlaceDetectorOptions other;
  other.window_close_length = 2;
  other.min_window_length = 2;
  other.min_place_frames = 3;
  for (const PlaceDetectorOptions& options : {PlaceDetectorOptions{}, other}) {
    const RunOutput reference = RunStream(frames, options);
    ASSERT_GE(reference.places.size(), 2u);
    for (size_t split = 0; split <= frames.size(); ++split) {
      SCOPED_TRACE(::testing::Message()
                   << "split at " << split << ", tau_n " << options.window_close_length);
      PlaceDetector first = MakeDetector(options);
      for (size_t i = 0; i < split; ++i) {
        absl::StatusOr<FrameResult> r = first.Push(i, frames[i]);
        ASSERT_TRUE(r.ok());
        ExpectSameResult(*r, reference.frames[i]);
      }
      std::string bytes;
      ASSERT_TRUE(first.ToProto().SerializeToString(&bytes));
      v1::PlaceDetectorState state;
      ASSERT_TRUE(state.ParseFromString(bytes));
      absl::StatusOr<PlaceDetector> second = PlaceDetector::FromProto(options, state);
      ASSERT_TRUE(second.ok()) << second.status();
      EXPECT_EQ(second->ToProto().SerializeAsString(), first.ToProto().SerializeAsString());
      for (size_t i = split; i < frames.size(); ++i) {
        absl::StatusOr<FrameResult> r = second->Push(i, frames[i]);
        ASSERT_TRUE(r.ok());
        ExpectSameResult(*r, reference.frames[i]);
      }
      ExpectSameFinish(second->Finish(), reference.finish);
    }
  }
}

TEST(PlaceDetectorStateTest, CountersSurviveARestore) {
  const std::vector<FrameFeatures> frames = RichStream();
  PlaceDetector d = MakeDetector();
  for (size_t i = 0; i < frames.size(); ++i) ASSERT_TRUE(d.Push(i, frames[i]).ok());
  absl::StatusOr<PlaceDetector> r = PlaceDetector::FromProto(PlaceDetectorOptions{}, d.ToProto());
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->frames_accepted(), frames.size());
  EXPECT_EQ(r->places_emitted(), d.places_emitted());
  EXPECT_EQ(r->places_discarded(), d.places_discarded());
  EXPECT_EQ(r->valid_windows(), d.valid_windows());
  EXPECT_EQ(r->noisy_windows(), d.noisy_windows());
  EXPECT_GT(d.valid_windows(), 0u);
  EXPECT_GT(d.noisy_windows(), 0u);
  EXPECT_GT(d.places_discarded(), 0u);
}

// A state in the middle of a window with a non-empty place and reservoir.
v1::PlaceDetectorState MidWindowState() {
  std::vector<FrameFeatures> frames = StreamBuilder(17).Scene(0, 20).Noise(4).Scene(1, 2).Build();
  PlaceDetector d = MakeDetector();
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_TRUE(d.Push(i, frames[i]).ok());
  v1::PlaceDetectorState s = d.ToProto();
  EXPECT_EQ(s.place_frames_size(), 20);
  EXPECT_TRUE(s.has_window());
  EXPECT_EQ(s.reservoir_size(), 1);
  return s;
}

TEST(PlaceDetectorStateTest, CorruptStatesAreRejected) {
  struct Case {
    const char* name;
    void (*mutate)(v1::PlaceDetectorState&);
    const char* needle;
  };
  const Case cases[] = {
      {"version", [](v1::PlaceDetectorState& s) { s.set_format_version(7); }, "format_version"},
      {"short descriptor",
       [](v1::PlaceDetectorState& s) { s.mutable_place_frames(3)->mutable_values()->RemoveLast(); },
       "place_frames[3].descriptor"},
      {"nan descriptor",
       [](v1::PlaceDetectorState& s) { s.mutable_reservoir(0)->set_values(5, NAN); },
       "reservoir[0].descriptor[5]"},
      {"negative descriptor",
       [](v1::PlaceDetectorState& s) { s.mutable_window()->mutable_frames(0)->set_values(0, -1); },
       "window.frames[0].descriptor[0]"},
      {"ids out of order",
       [](v1::PlaceDetectorState& s) { s.mutable_place_frames(5)->set_frame_id(2); },
       "place_frames[5].frame_id"},
      {"window before place",
       [](v1::PlaceDetectorState& s) { s.mutable_window()->mutable_frames(0)->set_frame_id(1); },
       "window.frames[0].frame_id"},
      {"hierarchy size",
       [](v1::PlaceDetectorState& s) {
         s.mutable_place_hierarchy()->mutable_pointer()->RemoveLast();
       },
       "place_hierarchy"},
      {"hierarchy pointer",
       [](v1::PlaceDetectorState& s) { s.mutable_place_hierarchy()->set_pointer(4, 2); },
       "pointer[4]"},
      {"hierarchy height",
       [](v1::PlaceDetectorState& s) { s.mutable_place_hierarchy()->set_height(2, -1.0); },
       "height[2]"},
      {"window order",
       [](v1::PlaceDetectorState& s) { s.mutable_window()->set_start_sequence(100); },
       "start_sequence"},
      {"window beyond stream",
       [](v1::PlaceDetectorState& s) { s.mutable_window()->set_end_sequence(1000); },
       "end_sequence"},
      {"reservoir without window", [](v1::PlaceDetectorState& s) { s.clear_window(); },
       "reservoir"},
      {"previous missing", [](v1::PlaceDetectorState& s) { s.clear_previous(); }, "previous"},
      {"previous too old", [](v1::PlaceDetectorState& s) { s.mutable_previous()->set_frame_id(3); },
       "previous.frame_id"},
      {"previous in the future",
       [](v1::PlaceDetectorState& s) { s.mutable_previous()->set_frame_id(1000); },
       "previous.frame_id"},
      {"frames_accepted too low", [](v1::PlaceDetectorState& s) { s.set_frames_accepted(3); },
       "frames_accepted"},
      {"no last id", [](v1::PlaceDetectorState& s) { s.clear_last_frame_id(); }, "last_frame_id"},
  };
  const v1::PlaceDetectorState good = MidWindowState();
  ASSERT_TRUE(PlaceDetector::FromProto(PlaceDetectorOptions{}, good).ok());
  for (const Case& c : cases) {
    v1::PlaceDetectorState s = good;
    c.mutate(s);
    absl::StatusOr<PlaceDetector> d = PlaceDetector::FromProto(PlaceDetectorOptions{}, s);
    ASSERT_FALSE(d.ok()) << c.name;
    EXPECT_EQ(d.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(std::string(d.status().message()), HasSubstr(c.needle)) << c.name;
  }
  PlaceDetectorOptions bad_options;
  bad_options.min_place_frames = 0;
  EXPECT_EQ(PlaceDetector::FromProto(bad_options, good).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(PlaceDetectorStateTest, RandomByteFlipsNeverCrash) {
  const std::string bytes = MidWindowState().SerializeAsString();
  std::mt19937 rng(18);
  std::uniform_int_distribution<size_t> pos(0, bytes.size() - 1);
  std::uniform_int_distribution<int> bit(0, 7);
  std::vector<FrameFeatures> next = StreamBuilder(19).Scene(1, 3).Build();
  int restored = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string corrupt = bytes;
    for (int flips = 0; flips < 3; ++flips) corrupt[pos(rng)] ^= static_cast<char>(1 << bit(rng));
    v1::PlaceDetectorState s;
    if (!s.ParseFromString(corrupt)) continue;
    absl::StatusOr<PlaceDetector> d = PlaceDetector::FromProto(PlaceDetectorOptions{}, s);
    if (!d.ok()) continue;
    ++restored;
    // A state that validates must keep working.
    for (int i = 0; i < 3; ++i) (void)d->Push(1'000'000 + i, next[i]);
    (void)d->Finish();
  }
  // Flips inside descriptor floats mostly leave a valid state.
  EXPECT_GT(restored, 0);
}

// ---- Real data ------------------------------------------------------------------

TEST(PlaceDetectorRealDataTest, GardensPointDayInvariants) {
  TOPOS_REQUIRE_GARDENS_POINT(gp_dir);
  const std::vector<std::filesystem::path> images = testing::ListImages(gp_dir / "day_right");
  ASSERT_EQ(images.size(), 200u);
  absl::StatusOr<std::unique_ptr<BubbleDescriptor>> bubble =
      BubbleDescriptor::Create(BubbleDescriptorOptions{});
  ASSERT_TRUE(bubble.ok()) << bubble.status();
  std::vector<FrameFeatures> frames(images.size());
  for (size_t i = 0; i < images.size(); ++i) {
    cv::Mat image = cv::imread(images[i].string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty()) << images[i];
    ASSERT_TRUE((*bubble)->Compute(image, &frames[i]).ok());
  }
  // The launch thresholds were tuned for the original descriptor's scale;
  // derive τ_κ / τ_κHue from this stream (the 80th percentile of consecutive
  // χ²) so the test exercises places, windows and subplaces.
  std::vector<double> kappa_i, kappa_h;
  for (size_t i = 1; i < frames.size(); ++i) {
    kappa_i.push_back(
        ChiSquareDistance(std::span(frames[i].descriptor).first(kIntensityBlockLength),
                          std::span(frames[i - 1].descriptor).first(kIntensityBlockLength)));
    kappa_h.push_back(
        ChiSquareDistance(std::span(frames[i].descriptor).subspan(kHueBlockBegin),
                          std::span(frames[i - 1].descriptor).subspan(kHueBlockBegin)));
  }
  auto percentile = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(q * (v.size() - 1))];
  };
  PlaceDetectorOptions options;
  options.intensity_coherency_threshold = percentile(kappa_i, 0.8);
  options.hue_coherency_threshold = percentile(kappa_h, 0.8);
  options.min_place_frames = 5;

  const PlaceDetectorOptions runs[] = {PlaceDetectorOptions{}, options};
  for (int run = 0; run < 2; ++run) {
    const PlaceDetectorOptions& o = runs[run];
    RunOutput out = RunStream(frames, o);
    std::set<uint64_t> seen;
    uint64_t last = 0;
    bool any = false;
    for (const DetectedPlace& p : out.places) {
      EXPECT_GE(p.frame_ids.size(), static_cast<size_t>(o.min_place_frames));
      ASSERT_EQ(p.descriptors.size(), p.frame_ids.size());
      EXPECT_EQ(p.mean.size(), static_cast<size_t>(kBubbleDescriptorLength));
      for (size_t j = 0; j < p.frame_ids.size(); ++j) {
        const uint64_t id = p.frame_ids[j];
        // Places are disjoint, ordered, and hold only informative frames.
        EXPECT_TRUE(seen.insert(id).second) << id;
        if (any) {
          EXPECT_GT(id, last);
        }
        last = id;
        any = true;
        EXPECT_TRUE(out.frames[id].informative);
        EXPECT_EQ(p.descriptors[j], frames[id].descriptor);
      }
      ASSERT_FALSE(p.subplaces.empty());
      std::set<int> members;
      for (const Subplace& s : p.subplaces) {
        ASSERT_FALSE(s.members.empty());
        EXPECT_TRUE(std::is_sorted(s.members.begin(), s.members.end()));
        for (int m : s.members) {
          EXPECT_GE(m, 0);
          EXPECT_LT(m, static_cast<int>(p.frame_ids.size()));
          EXPECT_TRUE(members.insert(m).second);
        }
      }
    }
    std::printf(
        "GardensPoint day_right, %s thresholds (tau_kappa %.3g, tau_kappaHue %.3g): "
        "%zu places, sizes:",
        run == 0 ? "default" : "data-derived", o.intensity_coherency_threshold,
        o.hue_coherency_threshold, out.places.size());
    for (const DetectedPlace& p : out.places) {
      std::printf(" %zu(%zu subplaces)", p.frame_ids.size(), p.subplaces.size());
    }
    std::printf("\n");
    // With thresholds from the data, the stream is cut into several places.
    if (run == 1) {
      EXPECT_GE(out.places.size(), 2u);
    }
  }
}

}  // namespace
}  // namespace topos
