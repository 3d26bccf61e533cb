// kBestPlace's path rule (core/place_memory.h): a best place that continues
// the path the previous place's best started is recognised above
// path_threshold instead of τ_r. Same hand-made 12-value views as
// place_memory_decisions_test.cc (tests/support/hand_made_places.h): with
// γ = 1000 no query frame gets an SVM vote, so every g is exactly the
// correlation of the means.
#include <limits>
#include <string>
#include <vector>

#include "core/place_memory.h"
#include "core/shifted_correlation.h"
#include "gtest/gtest.h"
#include "tests/support/hand_made_places.h"

namespace topos {
namespace {

constexpr int kDim = testing::kViewLength;
using testing::Mix;
using testing::Pattern;
using testing::Place;
using testing::Rho;
using testing::ThreePlaces;

// τ_r above every score of the queries below; the path rule off.
PlaceMemoryOptions Options() {
  PlaceMemoryOptions o;
  o.descriptor_length = kDim;
  o.rule = RecognitionRule::kBestPlace;
  o.recognition_threshold = 0.99;
  o.recognition_margin = 0.1;
  o.sequence_margin = 0.1;
  o.svm.gamma = 1000.0;
  return o;
}

PlaceMemoryOptions PathOptions() {
  PlaceMemoryOptions o = Options();
  o.path_threshold = 0.5;
  return o;
}

// 80 % B, 20 % A: B best by a clear margin, below τ_r, above path_threshold.
std::vector<float> NearB() { return Mix(Pattern(1), Pattern(2), 0.2f); }

TEST(PathRuleTest, QueryIsBetweenTheThresholds) {
  const std::vector<float> q = NearB();
  EXPECT_GT(Rho(q, Pattern(2)), PathOptions().path_threshold);
  EXPECT_LT(Rho(q, Pattern(2)), PathOptions().recognition_threshold);
  EXPECT_GT(Rho(q, Pattern(2)) - Rho(q, Pattern(1)), 0.1);
  EXPECT_GT(Rho(q, Pattern(2)) - Rho(q, Pattern(0)), 0.1);
}

TEST(PathRuleTest, OffByDefaultAndInOptionsWithoutIt) {
  EXPECT_FALSE(PlaceMemoryOptions{}.path_rule());
  EXPECT_FALSE(Options().path_rule());
  EXPECT_TRUE(PathOptions().path_rule());
  PlaceMemoryOptions walk = PathOptions();
  walk.rule = RecognitionRule::kTreeWalk;
  EXPECT_FALSE(walk.path_rule());
  PlaceMemoryOptions high = PathOptions();
  high.path_threshold = high.recognition_threshold;
  EXPECT_FALSE(high.path_rule());

  // The rule off: coming from P's path, B below τ_r is learned, and no path
  // is handed on.
  PlaceMemory m = ThreePlaces(Options());
  absl::StatusOr<Decision> d = m.Observe(Place(NearB(), 400), "s", {.path_place_id = 1});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_FALSE(d->recognition.on_path);
  EXPECT_EQ(d->path_place_id, 0u);
}

TEST(PathRuleTest, ANeighbourOfThePreviousBestIsRecognisedAbovePathThreshold) {
  PlaceMemory m = ThreePlaces(PathOptions());
  absl::StatusOr<Decision> d = m.Observe(Place(NearB(), 400), "s", {.path_place_id = 1});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 3u);
  EXPECT_TRUE(d->recognition.on_path);
  EXPECT_EQ(d->path_place_id, 3u);  // the path goes on from B
  EXPECT_EQ(d->path_from_id, 1u);
  EXPECT_EQ(d->path_length, 2);
  EXPECT_EQ(m.place(3)->frame_count(), 6);
}

TEST(PathRuleTest, NoStepBack) {
  // The path came to P from B: B again is a step back, not along the path.
  PlaceMemory m = ThreePlaces(PathOptions());
  absl::StatusOr<Decision> d = m.Observe(Place(NearB(), 400), "s",
                                         {.path_place_id = 1, .path_from_id = 3, .path_length = 2});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_FALSE(d->recognition.on_path);
  EXPECT_EQ(d->path_length, 1);  // B starts a new path
  EXPECT_EQ(d->path_from_id, 0u);
}

TEST(PathRuleTest, PathLengthCountsThePlacesBefore) {
  PlaceMemoryOptions o = PathOptions();
  o.path_length = 2;
  // P alone is a path of one: not enough, but the step is counted.
  PlaceMemory m = ThreePlaces(o);
  absl::StatusOr<Decision> d =
      m.Observe(Place(NearB(), 400), "s", {.path_place_id = 1, .path_length = 1});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_TRUE(d->recognition.on_path);
  EXPECT_FALSE(d->recognition.path_relaxed);
  EXPECT_EQ(d->path_place_id, 3u);
  EXPECT_EQ(d->path_from_id, 1u);
  EXPECT_EQ(d->path_length, 2);
  // A path of two (A, then P) is.
  PlaceMemory n = ThreePlaces(o);
  d = n.Observe(Place(NearB(), 400), "s",
                {.path_place_id = 1, .path_from_id = 2, .path_length = 2});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_TRUE(d->recognition.path_relaxed);
  EXPECT_EQ(d->path_length, 3);
}

TEST(PathRuleTest, AJumpNeedsTauR) {
  // A is not linked with B: no path, τ_r applies, the place is learned.
  PlaceMemory m = ThreePlaces(PathOptions());
  absl::StatusOr<Decision> d = m.Observe(Place(NearB(), 400), "s", {.path_place_id = 2});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_FALSE(d->recognition.on_path);
  // Learned, but its best place scored above path_threshold: the next place
  // may continue from B.
  EXPECT_EQ(d->path_place_id, 3u);
  EXPECT_EQ(d->path_length, 1);
  // Without any path, the same.
  PlaceMemory n = ThreePlaces(PathOptions());
  d = n.Observe(Place(NearB(), 400), "s");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_EQ(d->path_place_id, 3u);
}

TEST(PathRuleTest, ThePathPlaceItselfIsNotItsContinuation) {
  // The previous place's best was B; B again is no step along the path.
  PlaceMemory m = ThreePlaces(PathOptions());
  absl::StatusOr<Decision> d = m.Observe(Place(NearB(), 400), "s", {.path_place_id = 3});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_FALSE(d->recognition.on_path);
}

TEST(PathRuleTest, TheMarginStillApplies) {
  // 55 % B, 45 % A: B best and above path_threshold, but A is within 0.1.
  const std::vector<float> q = Mix(Pattern(1), Pattern(2), 0.45f);
  ASSERT_GT(Rho(q, Pattern(2)), 0.5);
  ASSERT_LT(Rho(q, Pattern(2)) - Rho(q, Pattern(1)), 0.3);
  PlaceMemoryOptions o = PathOptions();
  o.recognition_margin = 0.3;
  o.sequence_margin = 0.3;
  PlaceMemory m = ThreePlaces(o);
  absl::StatusOr<Decision> d = m.Observe(Place(q, 400), "s", {.path_place_id = 1});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_TRUE(d->recognition.on_path);
}

TEST(PathRuleTest, AWeakBestStartsNoPath) {
  // Pattern 3 resembles none of P, A, B: its best stays below path_threshold.
  PlaceMemory m = ThreePlaces(PathOptions());
  ASSERT_LT(Rho(Pattern(3), Pattern(0)), 0.5);
  ASSERT_LT(Rho(Pattern(3), Pattern(1)), 0.5);
  ASSERT_LT(Rho(Pattern(3), Pattern(2)), 0.5);
  absl::StatusOr<Decision> d = m.Observe(Place(Pattern(3), 400), "s");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_EQ(d->path_place_id, 0u);
}

TEST(PathRuleTest, LargeMemoriesTakeThePathsPlacesAsCandidates) {
  // Beyond exact_walk_max_places only the candidate index's places are
  // scored, and it proposes by rigid ρ. The query is B seen one column to
  // the side: ρ_S(q, B) = 1, but its rigid ρ prefers X, so the index
  // proposes X alone (candidate_count 1). B, the path's continuation from P,
  // must be scored all the same.
  std::vector<float> q(kDim);
  const std::vector<float> b = Pattern(2);
  for (int i = 0; i < kDim; ++i) q[i] = b[(i + 3) % kDim];
  const std::vector<float> x = Mix(q, Pattern(0), 0.6f);
  PlaceMemoryOptions o = PathOptions();
  o.exact_walk_max_places = 1;
  o.candidate_count = 1;
  o.verified_candidates = 1;
  o.view_column_length = 3;
  o.max_column_shift = 1;
  ASSERT_GT(Rho(q, x), Rho(q, b));
  ASSERT_NEAR(ShiftedCorrelation(q, b, 3, 1), 1.0, 1e-6);
  ASSERT_LT(ShiftedCorrelation(q, x, 3, 1), 0.89);
  auto memory = [&] {
    PlaceMemory m = *PlaceMemory::Create(o);
    EXPECT_TRUE(m.Learn(Place(Pattern(0), 100), "r").ok());
    EXPECT_TRUE(m.Learn(Place(x, 200), "r").ok());
    EXPECT_TRUE(m.Learn(Place(b, 300), "r", {.previous_place_id = 1}).ok());
    return m;
  };
  PlaceMemory without = memory();
  absl::StatusOr<Decision> d = without.Observe(Place(q, 400), "s");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->recognition.best_place_id, 2u);  // B was not a candidate
  EXPECT_EQ(d->kind, DecisionKind::kLearned);

  PlaceMemory with = memory();
  d = with.Observe(Place(q, 400), "s", {.path_place_id = 1});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 3u);
}

TEST(PathRuleTest, UnknownPathPlaceIsInvalid) {
  PlaceMemory m = ThreePlaces(PathOptions());
  absl::StatusOr<Decision> d = m.Observe(Place(NearB(), 400), "s", {.path_place_id = 9});
  EXPECT_EQ(d.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(d.status().message().find("path_place_id"), std::string_view::npos);
  EXPECT_EQ(m.size(), 3);
}

TEST(PathRuleTest, ThresholdMustBeANumberOrPlusInfinity) {
  PlaceMemoryOptions o = PathOptions();
  o.path_threshold = std::nan("");
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o.path_threshold = -std::numeric_limits<double>::infinity();
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o.path_threshold = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(o.Validate().ok());
  o.path_length = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(PathRuleStateTest, TheThresholdIsStoredOnlyWhenSet) {
  PlaceMemory on = ThreePlaces(PathOptions());
  topos::v1::MemoryState state = on.ToProto();
  ASSERT_TRUE(state.options().has_path_threshold());
  absl::StatusOr<PlaceMemory> back = PlaceMemory::FromProto(state);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_DOUBLE_EQ(back->options().path_threshold, 0.5);
  EXPECT_EQ(back->options().path_length, 1);
  EXPECT_EQ(state.options().path_length(), 0u);  // the default is not written

  // Off: absent, as in memories saved before the rule, which read back off.
  PlaceMemory off = ThreePlaces(Options());
  state = off.ToProto();
  EXPECT_FALSE(state.options().has_path_threshold());
  back = PlaceMemory::FromProto(state);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->options().path_threshold, std::numeric_limits<double>::infinity());
  EXPECT_FALSE(back->options().path_rule());
}

}  // namespace
}  // namespace topos
