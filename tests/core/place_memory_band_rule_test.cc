// kBestPlace's band rule (core/place_memory.h): when the best place's score
// or margin does not suffice, a place whose stored frames align with the
// detected place's frames along a sequence band is recognised — if the band
// holds the majority of the frames and beats every other compared place.
// Hand-made 64-value frames: pseudo-random views per learned frame, and
// revisit frames that mix a learned frame with fresh noise, so each frame's
// ρ with its counterpart is known (~0.77 or ~0.92) and ~0 with the rest.
// With γ = 1000 no query frame gets an SVM vote and τ_r 0.99 is above
// every g, so rules 1-2 always decline and only the band rule can recognise.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/place_memory.h"
#include "gtest/gtest.h"
#include "tests/support/random_views.h"
#include "topos/v1/memory_state.pb.h"

namespace topos {
namespace {

constexpr int kDim = testing::kRandomViewLength;
constexpr int kFramesPerPlace = 6;

// The shared random views (tests/support/random_views.h) under this file's names.
std::vector<float> View(uint64_t key) { return testing::RandomView(key); }
std::vector<float> Mix(const std::vector<float>& a, uint64_t noise_key, float alpha) {
  return testing::MixWithNoise(a, noise_key, alpha);
}

// The learned frame f of place p (ids 1-4: A, B, C, E along one route).
std::vector<float> LearnedFrame(int p, int f) { return View(100 * p + f); }

DetectedPlace Place(const std::vector<std::vector<float>>& frames, uint64_t first_id) {
  return testing::PlaceOfFrames(frames, first_id);
}

PlaceMemoryOptions Options() {
  PlaceMemoryOptions o;
  o.descriptor_length = kDim;
  o.rule = RecognitionRule::kBestPlace;
  o.recognition_threshold = 0.99;
  o.recognition_margin = 0.05;
  o.sequence_margin = 0.05;
  o.svm.gamma = 1000.0;
  o.band_threshold = 0.6;
  o.band_margin = 0.1;
  o.band_fraction = 0.5;
  return o;
}

// A (1) - B (2) - C (3) - E (4), learned in that order by one robot.
PlaceMemory Route(const PlaceMemoryOptions& options) {
  PlaceMemory m = *PlaceMemory::Create(options);
  uint64_t previous = 0;
  for (int p = 1; p <= 4; ++p) {
    std::vector<std::vector<float>> frames;
    for (int f = 0; f < kFramesPerPlace; ++f) frames.push_back(LearnedFrame(p, f));
    absl::StatusOr<Decision> d =
        m.Learn(Place(frames, 1000 * p), "learner", {.previous_place_id = previous});
    EXPECT_TRUE(d.ok()) << d.status();
    previous = d->place_id;
  }
  return m;
}

// A revisit of place p (frames first .. first + count - 1) at night: every
// frame ρ ≈ 0.77 with its counterpart.
DetectedPlace NightRevisit(int p, int first, int count) {
  std::vector<std::vector<float>> frames;
  for (int f = first; f < first + count; ++f) {
    frames.push_back(Mix(LearnedFrame(p, f), 90000 + 10 * p + f, 0.55f));
  }
  return Place(frames, 50000);
}

TEST(BandRuleTest, AlignedSequenceIsRecognised) {
  PlaceMemory m = Route(Options());
  absl::StatusOr<Recognition> r = m.Recognize(NightRevisit(2, 0, kFramesPerPlace));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LT(r->best_score, 0.99);  // rules 1-2 decline
  EXPECT_TRUE(r->recognized);
  EXPECT_TRUE(r->by_band);
  EXPECT_EQ(r->place_id, 2u);
  EXPECT_EQ(r->band_place_id, 2u);
  EXPECT_GT(r->band_score, 0.6);
  EXPECT_GE(r->band_score - r->band_runner_up_score, 0.1);

  // A part of the place, revisited at 1.25 learned frames per frame, too.
  std::vector<std::vector<float>> slow;
  for (int i = 0; i < 4; ++i) {
    const int f = static_cast<int>(std::lround(1.25 * i));
    slow.push_back(Mix(LearnedFrame(3, f), 91000 + i, 0.55f));
  }
  r = m.Recognize(Place(slow, 60000));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->by_band);
  EXPECT_EQ(r->place_id, 3u);

  // Observe merges it.
  absl::StatusOr<Decision> d = m.Observe(NightRevisit(2, 0, kFramesPerPlace), "night");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 2u);
  EXPECT_EQ(m.place(2)->frame_count(), 2 * kFramesPerPlace);
}

TEST(BandRuleTest, OffByDefaultAndAtInfinity) {
  PlaceMemoryOptions o = Options();
  o.band_threshold = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(o.band_rule());
  EXPECT_FALSE(PlaceMemoryOptions().band_rule());
  PlaceMemory m = Route(o);
  absl::StatusOr<Recognition> r = m.Recognize(NightRevisit(2, 0, kFramesPerPlace));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->recognized);
  EXPECT_EQ(r->band_place_id, 0u);
}

// The robot passes the end of C and walks on into a place the map does not
// hold: two frames align with C's last two, four with nothing. A band that
// holds the majority (three frames or more) of the place inside C mixes
// them with unrelated frames and stays below the threshold: declined. Asked
// for a third of the frames only, the same place would be merged into C.
TEST(BandRuleTest, PlaceNextToTheRightOneIsDeclined) {
  std::vector<std::vector<float>> frames;
  frames.push_back(Mix(LearnedFrame(3, 4), 92000, 0.7f));
  frames.push_back(Mix(LearnedFrame(3, 5), 92001, 0.7f));
  for (int f = 0; f < 4; ++f) frames.push_back(View(93000 + f));  // an unlearned place
  const DetectedPlace next = Place(frames, 70000);

  PlaceMemory m = Route(Options());
  absl::StatusOr<Recognition> r = m.Recognize(next);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->recognized);
  EXPECT_LT(r->band_score, 0.6);

  PlaceMemoryOptions third = Options();
  third.band_fraction = 0.3;
  PlaceMemory loose = Route(third);
  r = loose.Recognize(next);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->recognized);
  EXPECT_EQ(r->place_id, 3u);
}

// Two neighbouring places that look alike (C learned as a near-copy of B):
// B's band does not beat C's by the margin, so neither is recognised.
TEST(BandRuleTest, AliasedNeighbourIsDeclinedByTheMargin) {
  PlaceMemory m = *PlaceMemory::Create(Options());
  uint64_t previous = 0;
  for (int p = 1; p <= 4; ++p) {
    std::vector<std::vector<float>> frames;
    for (int f = 0; f < kFramesPerPlace; ++f) {
      frames.push_back(p == 3 ? Mix(LearnedFrame(2, f), 94000 + f, 0.95f) : LearnedFrame(p, f));
    }
    absl::StatusOr<Decision> d =
        m.Learn(Place(frames, 1000 * p), "learner", {.previous_place_id = previous});
    ASSERT_TRUE(d.ok()) << d.status();
    previous = d->place_id;
  }
  absl::StatusOr<Recognition> r = m.Recognize(NightRevisit(2, 0, kFramesPerPlace));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->recognized);
  EXPECT_GT(r->band_score, 0.6);
  EXPECT_LT(r->band_score - r->band_runner_up_score, 0.1);
}

// Rule 3 holds for the band too: the place the robot just left competes
// but is never recognised.
TEST(BandRuleTest, ThePreviousPlaceNeverWins) {
  PlaceMemory m = Route(Options());
  absl::StatusOr<Recognition> r =
      m.Recognize(NightRevisit(2, 0, kFramesPerPlace), {.previous_place_id = 2});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->recognized);
  EXPECT_NE(r->band_place_id, 2u);
}

TEST(BandRuleTest, BadOptionsNameTheField) {
  auto expect_bad = [](PlaceMemoryOptions o, const std::string& field) {
    const absl::Status s = o.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_NE(s.message().find(field), std::string::npos) << s;
    EXPECT_EQ(PlaceMemory::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  };
  PlaceMemoryOptions o = Options();
  o.band_threshold = std::nan("");
  expect_bad(o, "band_threshold");
  o.band_threshold = -std::numeric_limits<double>::infinity();
  expect_bad(o, "band_threshold");
  o = Options();
  o.band_margin = -0.01;
  expect_bad(o, "band_margin");
  o.band_margin = std::numeric_limits<double>::infinity();
  expect_bad(o, "band_margin");
  o = Options();
  o.band_fraction = 0.0;
  expect_bad(o, "band_fraction");
  o.band_fraction = 1.5;
  expect_bad(o, "band_fraction");
  o.band_fraction = std::nan("");
  expect_bad(o, "band_fraction");
  EXPECT_TRUE(Options().Validate().ok());
}

// The options are state: a restored memory decides the same, and a memory
// saved without them (before the rule existed) has the rule off.
TEST(BandRuleTest, OptionsSurviveTheStateAndOldStateIsOff) {
  PlaceMemory m = Route(Options());
  absl::StatusOr<PlaceMemory> restored = PlaceMemory::FromProto(m.ToProto());
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(restored->options().band_threshold, 0.6);
  EXPECT_EQ(restored->options().band_margin, 0.1);
  EXPECT_EQ(restored->options().band_fraction, 0.5);
  absl::StatusOr<Recognition> r = restored->Recognize(NightRevisit(2, 0, kFramesPerPlace));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->by_band);
  EXPECT_EQ(r->place_id, 2u);

  topos::v1::MemoryState old = m.ToProto();
  old.mutable_options()->clear_band_threshold();
  old.mutable_options()->clear_band_margin();
  old.mutable_options()->clear_band_fraction();
  restored = PlaceMemory::FromProto(old);
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_FALSE(restored->options().band_rule());
  r = restored->Recognize(NightRevisit(2, 0, kFramesPerPlace));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->recognized);
}

}  // namespace
}  // namespace topos
