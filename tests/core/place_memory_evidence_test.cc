// kBestPlace's evidence checks (core/place_memory.h, "Evidence checks"): a
// place rules 1-2 accept is still declined when it is a place the observing
// robot contributed to and its SVM's vote (the η part of g) is below
// min_own_place_svm_votes, or, with band_veto, when the detected place's
// frames line up best with another compared place's frames.
// Hand-made 64-value frames: pseudo-random views; with γ = 1000 no query
// frame gets an SVM vote, so g is the place mean's ρ alone.
#include <cstdint>
#include <limits>
#include <vector>

#include "core/place_memory.h"
#include "gtest/gtest.h"
#include "tests/support/random_views.h"

namespace topos {
namespace {

constexpr int kDim = testing::kRandomViewLength;
constexpr int kFrames = 6;

// The shared random views (tests/support/random_views.h) under this file's names.
std::vector<float> View(uint64_t key) { return testing::RandomView(key); }
std::vector<float> Mix(const std::vector<float>& a, uint64_t noise_key, float alpha) {
  return testing::MixWithNoise(a, noise_key, alpha);
}
DetectedPlace Place(const std::vector<std::vector<float>>& frames, uint64_t first_id) {
  return testing::PlaceOfFrames(frames, first_id);
}

PlaceMemoryOptions Options() {
  PlaceMemoryOptions o;
  o.descriptor_length = kDim;
  o.rule = RecognitionRule::kBestPlace;
  o.recognition_threshold = 0.5;
  o.recognition_margin = 0.05;
  o.sequence_margin = 0.05;
  o.svm.gamma = 1000.0;
  return o;
}

// Views v_0 .. v_5 of one spot.
std::vector<float> V(int f) { return View(700 + f); }

// Places 1 and 4: unrelated. Place 2 (B): v_0 .. v_5 in order. Place 3 (C):
// the same spots walked the other way, v_5 .. v_0, each seen with more
// noise, so C's mean is a worse match than B's for any walk of the spots.
PlaceMemory Map(const PlaceMemoryOptions& options) {
  PlaceMemory m = *PlaceMemory::Create(options);
  std::vector<std::vector<std::vector<float>>> places(4);
  for (int f = 0; f < kFrames; ++f) {
    places[0].push_back(View(100 + f));
    places[1].push_back(V(f));
    places[2].push_back(Mix(V(kFrames - 1 - f), 300 + f, 0.6f));
    places[3].push_back(View(400 + f));
  }
  for (int p = 0; p < 4; ++p) {
    absl::StatusOr<Decision> d = m.Learn(Place(places[p], 1000 * (p + 1)), "learner");
    EXPECT_TRUE(d.ok()) << d.status();
  }
  return m;
}

// A revisit walking the spots the way C did (v_5 .. v_0).
DetectedPlace ReverseWalk() {
  std::vector<std::vector<float>> frames;
  for (int f = 0; f < kFrames; ++f) frames.push_back(Mix(V(kFrames - 1 - f), 900 + f, 0.7f));
  return Place(frames, 50000);
}

TEST(EvidenceChecksTest, OffByDefaultRulesOneAndTwoDecide) {
  const PlaceMemoryOptions o = Options();
  EXPECT_EQ(o.min_own_place_svm_votes, 0.0);
  EXPECT_FALSE(o.band_veto);
  PlaceMemory m = Map(o);
  absl::StatusOr<Recognition> r = m.Recognize(ReverseWalk());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->recognized);
  EXPECT_EQ(r->place_id, 2u);  // the better mean, not the aligned frames
  EXPECT_FALSE(r->evidence_declined);
  // No SVM votes: g is its ρ part.
  EXPECT_NEAR(r->best_correlation, r->best_score, 1e-9);
  EXPECT_GT(r->best_score - r->runner_up_score, 0.05);
}

TEST(EvidenceChecksTest, VoteFloorDeclinesTheRobotsOwnPlaceByViewAlone) {
  PlaceMemoryOptions o = Options();
  o.min_own_place_svm_votes = 0.01;  // γ = 1000: no frame gets a vote
  // Another robot, or no robot (Recognize): rules 1-2 decide.
  absl::StatusOr<Recognition> r = Map(o).Recognize(ReverseWalk());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->recognized);
  PlaceMemory m = Map(o);
  absl::StatusOr<Decision> d = m.Observe(ReverseWalk(), "night");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 2u);
  EXPECT_FALSE(d->recognition.evidence_declined);
  // The robot that learned place 2: its own place by ρ alone is declined.
  m = Map(o);
  d = m.Observe(ReverseWalk(), "learner");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_TRUE(d->recognition.evidence_declined);
  EXPECT_EQ(d->recognition.best_place_id, 2u);
  EXPECT_GT(d->recognition.best_score, o.recognition_threshold);  // rules 1-2 alone accept

  // With a usable γ, B's own frames get B's votes and pass the floor.
  o = Options();
  o.svm = OneClassSvmParams();
  std::vector<std::vector<float>> frames;
  for (int f = 0; f < kFrames; ++f) frames.push_back(V(f));
  r = Map(o).Recognize(Place(frames, 60000));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->recognized);
  ASSERT_GT(r->best_score - r->best_correlation, 0.1);
  o.min_own_place_svm_votes = 0.1;
  m = Map(o);
  d = m.Observe(Place(frames, 60000), "learner");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 2u);
  EXPECT_FALSE(d->recognition.evidence_declined);
}

TEST(EvidenceChecksTest, BandVetoDeclinesFramesThatAlignWithAnotherPlace) {
  PlaceMemoryOptions o = Options();
  o.band_veto = true;
  PlaceMemory m = Map(o);
  absl::StatusOr<Recognition> r = m.Recognize(ReverseWalk());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->recognized);
  EXPECT_TRUE(r->evidence_declined);
  EXPECT_EQ(r->best_place_id, 2u);
  EXPECT_EQ(r->band_place_id, 3u);  // the frames walk C's way
  // Observe learns it (a duplicate, not a merge).
  absl::StatusOr<Decision> d = m.Observe(ReverseWalk(), "night");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);

  // A walk the way B was learned is confirmed by its band.
  std::vector<std::vector<float>> frames;
  for (int f = 0; f < kFrames; ++f) frames.push_back(Mix(V(f), 950 + f, 0.7f));
  r = Map(o).Recognize(Place(frames, 60000));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->recognized);
  EXPECT_EQ(r->place_id, 2u);
  EXPECT_EQ(r->band_place_id, 2u);
  EXPECT_FALSE(r->evidence_declined);
}

// The floor is part of the stored memory state (the server restores a map's
// memory from it, not from the config): a restored memory keeps it, and a
// state saved before the field existed has it off.
TEST(EvidenceChecksTest, FloorSurvivesTheStateAndOldStateIsOff) {
  PlaceMemoryOptions o = Options();
  o.min_own_place_svm_votes = 0.01;
  const PlaceMemory m = Map(o);
  absl::StatusOr<PlaceMemory> restored = PlaceMemory::FromProto(m.ToProto());
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(restored->options().min_own_place_svm_votes, 0.01);
  absl::StatusOr<Decision> d = restored->Observe(ReverseWalk(), "learner");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_TRUE(d->recognition.evidence_declined);

  topos::v1::MemoryState old = m.ToProto();
  old.mutable_options()->clear_min_own_place_svm_votes();
  restored = PlaceMemory::FromProto(old);
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(restored->options().min_own_place_svm_votes, 0.0);
  d = restored->Observe(ReverseWalk(), "learner");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 2u);
}

TEST(EvidenceChecksTest, BadFloorIsInvalid) {
  PlaceMemoryOptions o = Options();
  for (double bad : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    o.min_own_place_svm_votes = bad;
    EXPECT_FALSE(PlaceMemory::Create(o).ok()) << bad;
  }
  o.min_own_place_svm_votes = 0.3;
  EXPECT_TRUE(PlaceMemory::Create(o).ok());
}

}  // namespace
}  // namespace topos
