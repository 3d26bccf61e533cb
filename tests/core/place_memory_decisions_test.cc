// The kBestPlace recognition rule, topological links and the shift-tolerant
// ρ of core/place_memory.h, on hand-made 12-value place views (4 columns of
// 3, tests/support/hand_made_places.h) whose correlations the tests compute
// themselves. The SVMs get γ = 1000, so a query frame that is not a learned
// frame gets no vote (η = 0) and every score g is exactly the correlation of
// the means.
#include <string>
#include <vector>

#include "core/place_memory.h"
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

PlaceMemoryOptions BestPlaceOptions() {
  PlaceMemoryOptions o;
  o.descriptor_length = kDim;
  o.rule = RecognitionRule::kBestPlace;
  o.recognition_threshold = 0.5;
  o.recognition_margin = 0.3;
  o.sequence_margin = 0.1;
  o.svm.gamma = 1000.0;
  return o;
}

TEST(BestPlaceTest, AClearWinnerIsRecognised) {
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  // 90 % B, 10 % A: far closer to B than to anything else.
  const std::vector<float> q = Mix(Pattern(1), Pattern(2), 0.1f);
  ASSERT_GT(Rho(q, Pattern(2)) - Rho(q, Pattern(1)), 0.3);
  absl::StatusOr<Decision> d = m.Observe(Place(q, 400), "s");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 3u);
  EXPECT_EQ(d->recognition.best_place_id, 3u);
  EXPECT_NEAR(d->recognition.best_score, Rho(q, Pattern(2)), 1e-6);
  EXPECT_NEAR(d->recognition.runner_up_score, Rho(q, Pattern(1)), 1e-6);
  EXPECT_EQ(m.size(), 3);
  EXPECT_EQ(m.place(3)->frame_count(), 6);  // merged
}

TEST(BestPlaceTest, AWinnerWithoutMarginIsLearnedNotMerged) {
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  // 55 % B, 45 % A: B is best, above τ_r, but only ≈ 0.2 above A.
  const std::vector<float> q = Mix(Pattern(1), Pattern(2), 0.45f);
  const double margin = Rho(q, Pattern(2)) - Rho(q, Pattern(1));
  ASSERT_GT(Rho(q, Pattern(2)), 0.5);
  ASSERT_GT(margin, 0.1);
  ASSERT_LT(margin, 0.3);
  absl::StatusOr<Decision> d = m.Observe(Place(q, 400), "s");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_EQ(d->place_id, 4u);
  EXPECT_EQ(d->recognition.best_place_id, 3u);  // reported, not taken
  EXPECT_EQ(m.place(3)->frame_count(), 3);      // B untouched

  // The same query with a margin the winner does reach is recognised.
  PlaceMemoryOptions lenient = BestPlaceOptions();
  lenient.recognition_margin = 0.1;
  lenient.sequence_margin = 0.1;
  PlaceMemory n = ThreePlaces(lenient);
  d = n.Observe(Place(q, 400), "s");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 3u);
}

TEST(BestPlaceTest, TheThresholdStillApplies) {
  PlaceMemoryOptions o = BestPlaceOptions();
  const std::vector<float> q = Mix(Pattern(1), Pattern(2), 0.2f);
  o.recognition_threshold = 0.98;  // above every correlation of this query
  ASSERT_LT(Rho(q, Pattern(2)), o.recognition_threshold);
  ASSERT_GT(Rho(q, Pattern(2)) - Rho(q, Pattern(1)), o.recognition_margin);
  PlaceMemory m = ThreePlaces(o);
  absl::StatusOr<Decision> d = m.Observe(Place(q, 400), "s");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
}

TEST(BestPlaceTest, TheSequenceMarginAppliesAlongThePath) {
  // The query that lacked the margin above, coming from P, whose neighbour is
  // B: continuing the path needs only the sequence margin.
  const std::vector<float> q = Mix(Pattern(1), Pattern(2), 0.45f);
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  ASSERT_EQ(m.place(1)->neighbours, std::vector<uint64_t>{3});
  absl::StatusOr<Decision> d = m.Observe(Place(q, 400), "s", {.previous_place_id = 1});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 3u);

  // Coming from D (not linked with B), it is a jump and needs the full margin.
  PlaceMemory n = ThreePlaces(BestPlaceOptions());
  ASSERT_TRUE(n.Learn(Place(Pattern(3), 350), "r").ok());
  ASSERT_LT(Rho(q, Pattern(3)), Rho(q, Pattern(1)));  // A stays the runner-up
  d = n.Observe(Place(q, 400), "s", {.previous_place_id = 4});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
}

TEST(BestPlaceTest, SequenceHopsCountLinks) {
  // P - B - C: C is two links from P.
  PlaceMemoryOptions o = BestPlaceOptions();
  PlaceMemory m = ThreePlaces(o);
  ASSERT_TRUE(m.Learn(Place(Pattern(3), 500), "r", {.previous_place_id = 3}).ok());
  const std::vector<float> q = Mix(Pattern(1), Pattern(3), 0.45f);  // C best, small margin
  ASSERT_GT(Rho(q, Pattern(3)) - Rho(q, Pattern(1)), 0.1);
  ASSERT_LT(Rho(q, Pattern(3)) - Rho(q, Pattern(1)), 0.3);
  {
    PlaceMemory one = m;
    absl::StatusOr<Decision> d = one.Observe(Place(q, 600), "s", {.previous_place_id = 1});
    ASSERT_TRUE(d.ok());
    EXPECT_EQ(d->kind, DecisionKind::kLearned);  // 2 links > sequence_hops 1
  }
  o.sequence_hops = 2;
  topos::v1::MemoryState state = m.ToProto();
  state.mutable_options()->set_sequence_hops(2);
  absl::StatusOr<PlaceMemory> two = PlaceMemory::FromProto(state);
  ASSERT_TRUE(two.ok()) << two.status();
  absl::StatusOr<Decision> d = two->Observe(Place(q, 600), "s", {.previous_place_id = 1});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 4u);
}

TEST(BestPlaceTest, ThePlaceJustLeftIsNeverACandidate) {
  // A place that looks exactly like P, right after P: the detector has cut the
  // stream between them, so it is not P again.
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  absl::StatusOr<Decision> d = m.Observe(Place(Pattern(0), 400), "s", {.previous_place_id = 1});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_NE(d->recognition.best_place_id, 1u);
  // Without the context it is P.
  PlaceMemory n = ThreePlaces(BestPlaceOptions());
  d = n.Observe(Place(Pattern(0), 400), "s");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->place_id, 1u);
}

TEST(BestPlaceTest, DecisionsLinkTheRobotsPath) {
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  // Recognised B coming from A: A and B become neighbours.
  absl::StatusOr<Decision> d =
      m.Observe(Place(Mix(Pattern(1), Pattern(2), 0.1f), 400), "s", {.previous_place_id = 2});
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(m.place(2)->neighbours, std::vector<uint64_t>{3});
  EXPECT_EQ(m.place(3)->neighbours, (std::vector<uint64_t>{1, 2}));
  // Both records changed and must be persisted.
  EXPECT_NE(std::find(d->changed_places.begin(), d->changed_places.end(), 2u),
            d->changed_places.end());
  EXPECT_NE(std::find(d->changed_places.begin(), d->changed_places.end(), 3u),
            d->changed_places.end());
}

TEST(BestPlaceTest, AnUnknownPreviousPlaceIsRefused) {
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  const std::string before = m.ToProto().SerializeAsString();
  absl::StatusOr<Decision> d = m.Observe(Place(Pattern(1), 400), "s", {.previous_place_id = 9});
  EXPECT_EQ(d.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(d.status().message().find("previous_place_id"), std::string_view::npos);
  EXPECT_EQ(m.ToProto().SerializeAsString(), before);
  EXPECT_EQ(m.Learn(Place(Pattern(1), 400), "s", {.previous_place_id = 9}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(m.Recognize(Place(Pattern(1), 400), {.previous_place_id = 9}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(BestPlaceTest, ShiftTolerantCorrelationRecognisesASidewaysView) {
  // A's view seen one column further left (a robot beside the first one).
  auto columns = [](std::vector<int> ks) {
    std::vector<float> v;
    for (int k : ks) {
      const std::vector<float> p = Pattern(k);
      v.insert(v.end(), p.begin(), p.begin() + 3);
    }
    return v;
  };
  const std::vector<float> a = columns({0, 1, 2, 3});
  const std::vector<float> shifted = columns({1, 2, 3, 4});
  PlaceMemoryOptions rigid = BestPlaceOptions();
  rigid.recognition_threshold = 0.9;
  rigid.recognition_margin = 0.05;
  rigid.sequence_margin = 0.05;
  PlaceMemoryOptions tolerant = rigid;
  tolerant.view_column_length = 3;
  tolerant.max_column_shift = 1;
  for (const PlaceMemoryOptions& o : {rigid, tolerant}) {
    PlaceMemory m = *PlaceMemory::Create(o);
    ASSERT_TRUE(m.Learn(Place(a, 100), "r").ok());
    ASSERT_TRUE(m.Learn(Place(columns({4, 0, 3, 1}), 200), "r").ok());
    ASSERT_TRUE(m.Learn(Place(columns({2, 4, 0, 1}), 300), "r").ok());
    absl::StatusOr<Decision> d = m.Observe(Place(shifted, 400), "s");
    ASSERT_TRUE(d.ok()) << d.status();
    if (o.max_column_shift == 0) {
      EXPECT_EQ(d->kind, DecisionKind::kLearned);
    } else {
      EXPECT_EQ(d->kind, DecisionKind::kRecognized);
      EXPECT_EQ(d->place_id, 1u);
      EXPECT_NEAR(d->recognition.best_score, 1.0, 1e-6);
    }
  }
}

TEST(BestPlaceTest, OptionsAreValidated) {
  PlaceMemoryOptions o = BestPlaceOptions();
  o.sequence_margin = 0.5;  // above recognition_margin
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = BestPlaceOptions();
  o.recognition_margin = -0.1;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = BestPlaceOptions();
  o.max_column_shift = 1;  // no layout
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o.view_column_length = 5;  // does not divide 12
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o.view_column_length = 12;  // one column: nothing to shift
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o.view_column_length = 3;
  EXPECT_TRUE(o.Validate().ok());
  o.sequence_hops = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = BestPlaceOptions();
  o.rule = static_cast<RecognitionRule>(7);
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(BestPlaceStateTest, LinksAndOptionsSurviveARoundTrip) {
  PlaceMemoryOptions o = BestPlaceOptions();
  o.view_column_length = 3;
  o.max_column_shift = 1;
  o.sequence_hops = 2;
  PlaceMemory m = ThreePlaces(o);
  absl::StatusOr<PlaceMemory> back = PlaceMemory::FromProto(m.ToProto());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->ToProto().SerializeAsString(), m.ToProto().SerializeAsString());
  EXPECT_EQ(back->place(1)->neighbours, std::vector<uint64_t>{3});
  EXPECT_EQ(back->options().rule, RecognitionRule::kBestPlace);
  EXPECT_EQ(back->options().max_column_shift, 1);
  EXPECT_EQ(back->options().sequence_hops, 2);
  EXPECT_DOUBLE_EQ(back->options().recognition_margin, 0.3);
}

TEST(BestPlaceStateTest, BadLinksAreRefused) {
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  topos::v1::MemoryState state = m.ToProto();
  state.mutable_places(1)->add_neighbour_place_ids(1);  // A -> P, not back
  absl::StatusOr<PlaceMemory> r = PlaceMemory::FromProto(state);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("does not link it back"), std::string_view::npos);
  state = m.ToProto();
  state.mutable_places(1)->add_neighbour_place_ids(2);  // itself
  EXPECT_EQ(PlaceMemory::FromProto(state).status().code(), absl::StatusCode::kInvalidArgument);
  state = m.ToProto();
  state.mutable_places(1)->add_neighbour_place_ids(7);  // unknown
  EXPECT_EQ(PlaceMemory::FromProto(state).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(BestPlaceStateTest, MemoriesSavedBeforeTheRuleRunTheThesisWalk) {
  PlaceMemory m = ThreePlaces(BestPlaceOptions());
  topos::v1::MemoryState state = m.ToProto();
  topos::v1::PlaceMemoryOptionsState* o = state.mutable_options();
  o->clear_recognition_rule();
  o->clear_recognition_margin();
  o->clear_sequence_margin();
  o->clear_view_column_length();
  o->clear_max_column_shift();
  o->clear_sequence_hops();
  for (auto& p : *state.mutable_places()) p.clear_neighbour_place_ids();
  absl::StatusOr<PlaceMemory> old = PlaceMemory::FromProto(state);
  ASSERT_TRUE(old.ok()) << old.status();
  EXPECT_EQ(old->options().rule, RecognitionRule::kTreeWalk);
  EXPECT_EQ(old->options().max_column_shift, 0);
  EXPECT_EQ(old->options().sequence_hops, 1);
  EXPECT_TRUE(old->place(1)->neighbours.empty());
}

}  // namespace
}  // namespace topos
