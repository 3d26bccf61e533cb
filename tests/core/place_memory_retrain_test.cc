// Bounded retraining (core/place_memory.h, PlaceMemoryOptions::
// node_retrain_budget): the budget bounds the SVMs a learn or merge trains,
// the deferred retrains are done later and then leave the memory an
// unbudgeted one would have, recognition never decides on a stale model,
// and the stale state survives ToProto/FromProto. SVM trainings are counted
// with training_count(), never timed.
#include <algorithm>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/place_memory.h"
#include "gtest/gtest.h"
#include "tests/support/random_views.h"

namespace topos {
namespace {

using testing::MixWithNoise;
using testing::PlaceOfFrames;
using testing::RandomView;

// Places in clusters of 8 around a shared view (so the single-linkage tree
// has structure), each of `frames` frames of its own view that vary along
// two fixed directions, as real frames vary with a few viewpoint modes (in
// isotropic noise every fresh frame would be an outlier to every SVM).
std::vector<float> ViewOf(int place) {
  return MixWithNoise(RandomView(1000 + place / 8), 5000 + place, 0.8f);
}

DetectedPlace PlaceAt(int place, int frames, uint64_t salt) {
  const std::vector<float> view = ViewOf(place);
  const std::vector<float> mode_a = RandomView(7);
  const std::vector<float> mode_b = RandomView(8);
  std::vector<std::vector<float>> f;
  for (int k = 0; k < frames; ++k) {
    // Two coordinates in [-1, 1) from the frame's key.
    const std::vector<float> c = RandomView(salt * 100 + k);
    std::vector<float> x = view;
    for (size_t i = 0; i < x.size(); ++i) {
      x[i] += 0.1f * ((2 * c[0] - 3) * (mode_a[i] - 1.5f) + (2 * c[1] - 3) * (mode_b[i] - 1.5f));
    }
    f.push_back(x);
  }
  return PlaceOfFrames(f, salt * 100);
}

// The thesis walk with a small training cap, so that one learn's frames
// often enter many ancestors' samples (the bursts of BENCHMARKS.md).
PlaceMemoryOptions WalkOptions(int budget) {
  PlaceMemoryOptions o;
  o.descriptor_length = testing::kRandomViewLength;
  o.max_training_vectors = 4;
  o.recognition_threshold = 1.2;
  o.node_retrain_budget = budget;
  return o;
}

PlaceMemory Make(const PlaceMemoryOptions& o) {
  absl::StatusOr<PlaceMemory> m = PlaceMemory::Create(o);
  EXPECT_TRUE(m.ok()) << m.status();
  return *std::move(m);
}

// ToProto without the budget option, to compare memories that differ in it.
std::string StateBytes(const PlaceMemory& m) {
  topos::v1::MemoryState s = m.ToProto();
  s.mutable_options()->clear_node_retrain_budget();
  return s.SerializeAsString();
}

TEST(BoundedRetrainTest, TheBudgetBoundsTrainingsPerLearn) {
  constexpr int kBudget = 2;
  PlaceMemory bounded = Make(WalkOptions(kBudget));
  PlaceMemory unbounded = Make(WalkOptions(-1));
  int64_t largest_unbounded = 0;
  int deferring_learns = 0;
  for (int p = 0; p < 160; ++p) {
    const DetectedPlace place = PlaceAt(p, 3, p);
    const int64_t before = bounded.training_count();
    ASSERT_TRUE(bounded.Learn(place, "r").ok());
    // One model for the new leaf (its single subplace shares it) plus at
    // most the budget's internal nodes.
    EXPECT_LE(bounded.training_count() - before, 1 + kBudget) << "learn " << p;
    deferring_learns += bounded.pending_retrains() > 0 ? 1 : 0;
    const int64_t unbounded_before = unbounded.training_count();
    ASSERT_TRUE(unbounded.Learn(place, "r").ok());
    largest_unbounded = std::max(largest_unbounded, unbounded.training_count() - unbounded_before);
  }
  // The bound bit: without it some learn trained more, and work was deferred.
  EXPECT_GT(largest_unbounded, 1 + kBudget);
  EXPECT_GT(deferring_learns, 0);
}

TEST(BoundedRetrainTest, PendingRetrainsAreDoneAndLeaveTheUnboundedMemory) {
  PlaceMemory bounded = Make(WalkOptions(0));
  PlaceMemory unbounded = Make(WalkOptions(-1));
  for (int p = 0; p < 60; ++p) {
    ASSERT_TRUE(bounded.Learn(PlaceAt(p, 3, p), "r").ok());
    ASSERT_TRUE(unbounded.Learn(PlaceAt(p, 3, p), "r").ok());
  }
  // Budget 0: every internal node is pending.
  ASSERT_EQ(bounded.pending_retrains(), bounded.tree().internal_count());
  EXPECT_NE(StateBytes(bounded), StateBytes(unbounded));
  const std::vector<int> first = bounded.RetrainPending(5);
  EXPECT_EQ(first.size(), 5u);
  EXPECT_EQ(bounded.pending_retrains(), bounded.tree().internal_count() - 5);
  for (int key : first) EXPECT_FALSE(bounded.node(key).stale);
  bounded.RetrainPending(-1);
  EXPECT_EQ(bounded.pending_retrains(), 0);
  // Rule 3: nothing pending, the same bytes as the unbudgeted memory; and
  // fewer trainings (each node trained once, not on every sample change).
  EXPECT_EQ(StateBytes(bounded), StateBytes(unbounded));
  EXPECT_LT(bounded.training_count(), unbounded.training_count());
}

TEST(BoundedRetrainTest, LaterLearnsSpendTheirBudgetOnTheBacklog) {
  PlaceMemory bounded = Make(WalkOptions(0));
  PlaceMemory unbounded = Make(WalkOptions(-1));
  for (int p = 0; p < 40; ++p) {
    ASSERT_TRUE(bounded.Learn(PlaceAt(p, 3, p), "r").ok());
    ASSERT_TRUE(unbounded.Learn(PlaceAt(p, 3, p), "r").ok());
  }
  ASSERT_GT(bounded.pending_retrains(), 0);
  // The same memory with a budget above the rate of changed samples: the
  // backlog shrinks learn by learn until nothing is pending.
  absl::StatusOr<PlaceMemory> restored = [&] {
    topos::v1::MemoryState s = bounded.ToProto();
    s.mutable_options()->set_node_retrain_budget(12);
    return PlaceMemory::FromProto(s);
  }();
  ASSERT_TRUE(restored.ok()) << restored.status();
  PlaceMemory& m = *restored;
  ASSERT_EQ(m.pending_retrains(), bounded.pending_retrains());
  int p = 40;
  for (; p < 200 && m.pending_retrains() > 0; ++p) {
    absl::StatusOr<Decision> d = m.Learn(PlaceAt(p, 3, p), "r");
    ASSERT_TRUE(d.ok());
    ASSERT_TRUE(unbounded.Learn(PlaceAt(p, 3, p), "r").ok());
    // Every node the budgeted memory has retrained holds the model the
    // unbudgeted one trained (listing for persisting: the test below).
    for (int key = 0; key < m.tree().internal_count(); ++key) {
      if (!m.node(key).stale && m.node(key).model != unbounded.node(key).model) {
        ADD_FAILURE() << "node " << key << " is up to date with another model";
      }
    }
  }
  EXPECT_EQ(m.pending_retrains(), 0) << "after " << p - 40 << " learns";
  EXPECT_EQ(StateBytes(m), StateBytes(unbounded));
}

TEST(BoundedRetrainTest, ChangedNodesListEveryRetrainedRecord) {
  PlaceMemory m = Make(WalkOptions(3));
  for (int p = 0; p < 80; ++p) {
    topos::v1::MemoryState before = m.ToProto();
    absl::StatusOr<Decision> d = m.Learn(PlaceAt(p, 3, p), "r");
    ASSERT_TRUE(d.ok());
    const topos::v1::MemoryState after = m.ToProto();
    for (int key = 0; key < after.nodes_size(); ++key) {
      const bool changed = key >= before.nodes_size() ||
                           before.nodes(key).SerializeAsString() !=
                               after.nodes(key).SerializeAsString();
      const bool listed = std::find(d->changed_nodes.begin(), d->changed_nodes.end(), key) !=
                          d->changed_nodes.end();
      if (changed) {
        EXPECT_TRUE(listed) << "learn " << p << ", node " << key;
      }
    }
  }
}

// Recognition of every learned place's fresh frames with the walk (few
// places) or the candidate search (exact_walk_max_places below the size).
void ExpectStaleReadsRecogniseNothing(PlaceMemoryOptions o, int places) {
  o.node_retrain_budget = 0;
  PlaceMemory bounded = Make(o);
  o.node_retrain_budget = -1;
  PlaceMemory unbounded = Make(o);
  for (int p = 0; p < places; ++p) {
    ASSERT_TRUE(bounded.Learn(PlaceAt(p, 3, p), "r").ok());
    ASSERT_TRUE(unbounded.Learn(PlaceAt(p, 3, p), "r").ok());
  }
  int recognised = 0;
  int declined_as_stale = 0;
  for (int p = 0; p < places; ++p) {
    const DetectedPlace query = PlaceAt(p, 4, 900 + p);
    absl::StatusOr<Recognition> want = unbounded.Recognize(query);
    absl::StatusOr<Recognition> got = bounded.Recognize(query);
    ASSERT_TRUE(want.ok() && got.ok());
    EXPECT_FALSE(want->stale_model);
    recognised += want->recognized ? 1 : 0;
    if (got->recognized) {
      // Rule 4: a recognition is the unbudgeted memory's.
      EXPECT_FALSE(got->stale_model);
      EXPECT_TRUE(want->recognized);
      EXPECT_EQ(got->place_id, want->place_id);
      EXPECT_EQ(got->subplace, want->subplace);
      EXPECT_EQ(got->score, want->score);
    }
    if (got->stale_model) {
      EXPECT_FALSE(got->recognized);
      declined_as_stale += want->recognized ? 1 : 0;
    }
  }
  // Queries the unbudgeted memory recognises, and the stale models decline.
  EXPECT_GT(recognised, 0);
  EXPECT_GT(declined_as_stale, 0);
  // Once retrained, the same decisions.
  bounded.RetrainPending(-1);
  for (int p = 0; p < places; ++p) {
    const DetectedPlace query = PlaceAt(p, 4, 900 + p);
    absl::StatusOr<Recognition> want = unbounded.Recognize(query);
    absl::StatusOr<Recognition> got = bounded.Recognize(query);
    ASSERT_TRUE(want.ok() && got.ok());
    EXPECT_EQ(got->recognized, want->recognized) << "place " << p;
    EXPECT_EQ(got->place_id, want->place_id);
    EXPECT_EQ(got->score, want->score);
  }
}

TEST(BoundedRetrainTest, TheWalkRecognisesNothingOnAStaleNode) {
  ExpectStaleReadsRecogniseNothing(WalkOptions(0), 12);
}

TEST(BoundedRetrainTest, TheCandidateConfirmationRecognisesNothingOnAStaleNode) {
  PlaceMemoryOptions o = WalkOptions(0);
  o.exact_walk_max_places = 8;
  o.confirm_levels = 1;
  ExpectStaleReadsRecogniseNothing(o, 48);
}

// Observe over revisits: the decisions of two memories, step by step.
void ExpectSameDecisions(PlaceMemoryOptions a, PlaceMemoryOptions b, bool same_state) {
  PlaceMemory ma = Make(a);
  PlaceMemory mb = Make(b);
  int recognised = 0;
  uint64_t previous = 0;
  for (int step = 0; step < 150; ++step) {
    // Forty places, then revisits of them in a shuffled order, new ones between.
    const int place = step < 40 ? step : (step % 3 == 0 ? 40 + step : (step * 17) % 40);
    const DetectedPlace query = PlaceAt(place, 4, 3000 + step);
    const ObserveContext context{.previous_place_id = previous};
    absl::StatusOr<Decision> da = ma.Observe(query, "r", context);
    absl::StatusOr<Decision> db = mb.Observe(query, "r", context);
    ASSERT_TRUE(da.ok() && db.ok()) << da.status() << db.status();
    ASSERT_EQ(da->kind, db->kind) << "step " << step;
    ASSERT_EQ(da->place_id, db->place_id) << "step " << step;
    ASSERT_EQ(da->subplace, db->subplace);
    ASSERT_EQ(da->score, db->score);
    ASSERT_EQ(da->recognition.best_place_id, db->recognition.best_place_id);
    ASSERT_EQ(da->recognition.runner_up_score, db->recognition.runner_up_score);
    recognised += da->kind == DecisionKind::kRecognized ? 1 : 0;
    previous = da->place_id;
  }
  EXPECT_GT(recognised, 10);
  if (same_state) {
    EXPECT_EQ(StateBytes(ma), StateBytes(mb));
  }
}

TEST(BoundedRetrainTest, AnUnlimitedBudgetDecidesAsBefore) {
  // -1 is the code path without a budget; a budget no learn reaches must
  // decide, train and store the same.
  PlaceMemoryOptions large = WalkOptions(1 << 20);
  large.exact_walk_max_places = 16;
  PlaceMemoryOptions unlimited = large;
  unlimited.node_retrain_budget = -1;
  ExpectSameDecisions(unlimited, large, /*same_state=*/true);
}

TEST(BoundedRetrainTest, TheBestPlaceRuleDecidesAsWithoutABudget) {
  // Rule 4: kBestPlace reads no internal-node model, so even budget 0 (no
  // internal node ever trained by a learn) gives the same decisions.
  PlaceMemoryOptions o = WalkOptions(-1);
  o.rule = RecognitionRule::kBestPlace;
  o.recognition_threshold = 1.2;
  o.recognition_margin = 0.1;
  o.sequence_margin = 0.05;
  o.exact_walk_max_places = 16;
  PlaceMemoryOptions zero = o;
  zero.node_retrain_budget = 0;
  ExpectSameDecisions(o, zero, /*same_state=*/false);
}

TEST(BoundedRetrainTest, StaleNodesSurviveARestore) {
  PlaceMemory m = Make(WalkOptions(1));
  for (int p = 0; p < 50; ++p) ASSERT_TRUE(m.Learn(PlaceAt(p, 3, p), "r").ok());
  ASSERT_GT(m.pending_retrains(), 0);
  const topos::v1::MemoryState state = m.ToProto();
  EXPECT_EQ(state.options().node_retrain_budget(), 1u);
  absl::StatusOr<PlaceMemory> restored = PlaceMemory::FromProto(state);
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(restored->options().node_retrain_budget, 1);
  EXPECT_EQ(restored->pending_retrains(), m.pending_retrains());
  for (int key = 0; key < m.tree().internal_count(); ++key) {
    EXPECT_EQ(restored->node(key).stale, m.node(key).stale) << key;
  }
  // Both go on alike.
  for (int p = 50; p < 60; ++p) {
    ASSERT_TRUE(m.Learn(PlaceAt(p, 3, p), "r").ok());
    ASSERT_TRUE(restored->Learn(PlaceAt(p, 3, p), "r").ok());
  }
  EXPECT_EQ(restored->ToProto().SerializeAsString(), m.ToProto().SerializeAsString());
  // A memory saved without the field is unlimited.
  PlaceMemory plain = Make(WalkOptions(-1));
  EXPECT_FALSE(plain.ToProto().options().has_node_retrain_budget());
}

TEST(BoundedRetrainTest, TheBudgetIsValidated) {
  PlaceMemoryOptions o = WalkOptions(-2);
  absl::Status s = o.Validate();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("node_retrain_budget"), std::string::npos) << s;
  PlaceMemory m = Make(WalkOptions(0));
  topos::v1::MemoryState state = m.ToProto();
  state.mutable_options()->set_node_retrain_budget(4000000000u);
  absl::StatusOr<PlaceMemory> restored = PlaceMemory::FromProto(state);
  EXPECT_EQ(restored.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(restored.status().message().find("node_retrain_budget"), std::string::npos)
      << restored.status();
  // Every budget Validate() accepts survives a save (it was cut at 2^30).
  PlaceMemory widest = Make(WalkOptions(std::numeric_limits<int>::max()));
  absl::StatusOr<PlaceMemory> reopened = PlaceMemory::FromProto(widest.ToProto());
  ASSERT_TRUE(reopened.ok()) << reopened.status();
  EXPECT_EQ(reopened->options().node_retrain_budget, std::numeric_limits<int>::max());
}

}  // namespace
}  // namespace topos
