// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/place_memory.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/bubble_descriptor.h"
#include "core/one_class_svm.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "tests/support/test_data.h"

namespace topos {
namespace {

constexpr int kDim = kBubbleDescriptorLength;

// Synthetic descriptors shaped like bubble log-invariants: a shared positive
// profile, a per-place offset pattern (per-coordinate sd 0.1), a per-subplace
// one (sd 0.06) and per-frame variation (sd 0.085 per value), chosen so that
// — as measured on GardensPoint bubble descriptors — every pair correlates
// strongly and the mean scaled squared distance is ≈ 0.14 inside a place and
// ≈ 0.3 between places. Like real frames (which vary with a few viewpoint
// modes), the frame variation lives in 3 fixed directions plus a little
// isotropic noise; isotropic 600-d noise would make every training frame a
// support vector and every fresh frame an outlier, which real data does not.
std::vector<float> Profile() {
  std::vector<float> p(kDim);
  for (int i = 0; i < kDim; ++i) p[i] = 10.0f + 3.0f * std::sin(0.05f * i);
  return p;
}

std::vector<float> Offset(uint32_t place_seed) {
  std::mt19937 rng(place_seed * 7919u + 13u);
  std::normal_distribution<float> n(0.0f, 1.0f);
  std::vector<float> o(kDim);
  for (float& v : o) v = n(rng);
  return o;
}

// Frames of `place_seed`; subplace_sizes splits them into subplaces whose
// frames get an extra subplace-specific offset (sd 0.4) so they cluster.
DetectedPlace MakePlace(uint32_t place_seed, std::vector<int> subplace_sizes, uint32_t frame_seed,
                        uint64_t first_frame_id = 0, std::vector<int> subplace_ids = {}) {
  const std::vector<float> profile = Profile();
  const std::vector<float> offset = Offset(place_seed);
  static const std::vector<std::vector<float>> modes = [] {
    std::vector<std::vector<float>> m;
    for (uint32_t k = 0; k < 3; ++k) {
      std::vector<float> u = Offset(900000u + k);
      for (float& v : u) v *= 0.085f / std::sqrt(3.0f);
      m.push_back(u);
    }
    return m;
  }();
  std::mt19937 rng(frame_seed * 104729u + 7u);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  std::normal_distribution<float> unit(0.0f, 1.0f);
  DetectedPlace d;
  for (size_t s = 0; s < subplace_sizes.size(); ++s) {
    const int sub_id = subplace_ids.empty() ? static_cast<int>(s) : subplace_ids[s];
    const std::vector<float> sub = Offset(place_seed * 1000u + 500u + sub_id);
    Subplace sp;
    for (int k = 0; k < subplace_sizes[s]; ++k) {
      std::vector<float> x(kDim, 0.0f);
      for (const std::vector<float>& mode : modes) {
        const float c = unit(rng);
        for (int i = 0; i < kDim; ++i) x[i] += c * mode[i];
      }
      for (int i = 0; i < kDim; ++i) {
        x[i] += profile[i] + 0.1f * offset[i] + 0.06f * sub[i] + noise(rng);
      }
      sp.members.push_back(static_cast<int>(d.descriptors.size()));
      d.frame_ids.push_back(first_frame_id + d.descriptors.size());
      d.descriptors.push_back(std::move(x));
    }
    d.subplaces.push_back(std::move(sp));
  }
  return d;
}

// The synthetic tests check the mechanics (walk, subplaces, merging,
// caps, state) with τ_r = 1.5: on synthetic frames the internal-node votes sit
// near 0.8, so the default 1.8 would make them test the generator's
// constants instead. The default options are checked on real descriptors in
// DefaultVotesOnRealDescriptors.
constexpr double kTestThreshold = 1.5;

PlaceMemoryOptions TestOptions() {
  PlaceMemoryOptions o;
  o.recognition_threshold = kTestThreshold;
  return o;
}

PlaceMemory NewMemory(PlaceMemoryOptions options = TestOptions()) {
  absl::StatusOr<PlaceMemory> m = PlaceMemory::Create(options);
  EXPECT_TRUE(m.ok()) << m.status();
  return *std::move(m);
}

std::string PathString(const Recognition& r) {
  std::string out;
  for (const RecognitionStep& s : r.path) {
    out += (s.node.is_leaf ? " leaf " : " node ") + std::to_string(s.node.index) + ":" +
           std::to_string(s.score);
  }
  return out;
}

std::string Bytes(const PlaceMemory& m) {
  std::string out;
  m.ToProto().SerializeToString(&out);
  return out;
}

// Learns places with seeds 1..count (place 3 has two subplaces).
void LearnSeeds(PlaceMemory& m, int count) {
  for (int s = 1; s <= count; ++s) {
    const std::vector<int> sizes = s == 3 ? std::vector<int>{8, 8} : std::vector<int>{10};
    ASSERT_TRUE(m.Learn(MakePlace(s, sizes, s), "robot-a").ok());
  }
}

TEST(PlaceMemoryTest, CreateValidatesOptions) {
  auto expect_field = [](PlaceMemoryOptions o, const std::string& field) {
    absl::StatusOr<PlaceMemory> m = PlaceMemory::Create(o);
    ASSERT_FALSE(m.ok()) << field;
    EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(m.status().message().find(field), std::string::npos) << m.status();
  };
  PlaceMemoryOptions o;
  o.recognition_threshold = std::nan("");
  expect_field(o, "recognition_threshold");
  o = {};
  o.svm.nu = 1.5;
  expect_field(o, "nu");
  o = {};
  o.svm.gamma = 0.0;
  expect_field(o, "gamma");
  o = {};
  o.max_training_vectors = 0;
  expect_field(o, "max_training_vectors");
  o = {};
  o.min_places_for_recognition = 0;
  expect_field(o, "min_places_for_recognition");
  o = {};
  o.candidate_count = -1;
  expect_field(o, "candidate_count");
  EXPECT_TRUE(PlaceMemory::Create({}).ok());
  EXPECT_EQ(PlaceMemoryOptions{}.recognition_threshold, 1.8);
}

TEST(PlaceMemoryTest, LearnsWithoutRecognisingBelowMinPlaces) {
  PlaceMemory m = NewMemory();
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<Decision> d = m.Observe(MakePlace(1, {10}, 100 + i), "robot-a");
    ASSERT_TRUE(d.ok()) << d.status();
    EXPECT_EQ(d->kind, DecisionKind::kLearned);
    EXPECT_EQ(d->place_id, static_cast<uint64_t>(i + 1));
  }
  // The same place a fourth time is now recognised.
  absl::StatusOr<Decision> d = m.Observe(MakePlace(1, {10}, 200), "robot-b");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(m.size(), 3);
}

TEST(PlaceMemoryTest, RecognisesALearnedPlaceWithTheRightSubplace) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 8);
  // Only the second subplace of place 3, with fresh noise.
  const DetectedPlace query = MakePlace(3, {9}, 77, 1000, {1});
  absl::StatusOr<Recognition> r = m.Recognize(query);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->recognized) << PathString(*r);
  EXPECT_EQ(r->place_id, 3u);
  EXPECT_EQ(r->subplace, 1);
  EXPECT_FALSE(r->used_candidate_search);
  ASSERT_FALSE(r->path.empty());
  EXPECT_EQ(r->path.back().node, TreeNode::Leaf(2));
  for (const RecognitionStep& step : r->path) EXPECT_GT(step.score, kTestThreshold);
  EXPECT_GT(r->score, kTestThreshold);

  const absl::StatusOr<Recognition> first = m.Recognize(MakePlace(3, {9}, 78, 1000, {0}));
  ASSERT_TRUE(first.ok() && first->recognized) << PathString(*first);
  EXPECT_EQ(first->subplace, 0);
}

TEST(PlaceMemoryTest, FarQueryIsLearned) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 8);
  absl::StatusOr<Recognition> r = m.Recognize(MakePlace(99, {10}, 5));
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->recognized);
  EXPECT_LE(r->score, kTestThreshold);
  absl::StatusOr<Decision> d = m.Observe(MakePlace(99, {10}, 5), "robot-a");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->kind, DecisionKind::kLearned);
  EXPECT_EQ(d->place_id, 9u);
  EXPECT_EQ(m.size(), 9);
}

TEST(PlaceMemoryTest, RecognitionThresholdIsRespected) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 6);
  const DetectedPlace query = MakePlace(4, {10}, 31);
  absl::StatusOr<Recognition> r = m.Recognize(query);
  ASSERT_TRUE(r.ok() && r->recognized);
  double lowest = std::numeric_limits<double>::infinity();
  for (const RecognitionStep& s : r->path) lowest = std::min(lowest, s.score);

  // The walk needs g > τ_r at every level: τ_r = the lowest g stops it.
  topos::v1::MemoryState state = m.ToProto();
  state.mutable_options()->set_recognition_threshold(lowest);
  absl::StatusOr<PlaceMemory> strict = PlaceMemory::FromProto(state);
  ASSERT_TRUE(strict.ok()) << strict.status();
  EXPECT_FALSE(strict->Recognize(query)->recognized);
  state.mutable_options()->set_recognition_threshold(std::nextafter(lowest, 0.0));
  absl::StatusOr<PlaceMemory> loose = PlaceMemory::FromProto(state);
  ASSERT_TRUE(loose.ok());
  EXPECT_TRUE(loose->Recognize(query)->recognized);
}

// The record-at-a-time restore is FromProto; a record count that disagrees
// with next_place_id is an error wherever it shows.
TEST(PlaceMemoryTest, RestorerRebuildsTheMemoryRecordByRecord) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 6);
  const topos::v1::MemoryState state = m.ToProto();
  absl::StatusOr<PlaceMemory::Restorer> r = PlaceMemory::Restorer::Begin(state);
  ASSERT_TRUE(r.ok()) << r.status();
  for (const auto& place : state.places()) ASSERT_TRUE(r->AddPlace(place).ok());
  EXPECT_EQ(r->AddPlace(state.places(0)).code(), absl::StatusCode::kInvalidArgument);
  for (const auto& node : state.nodes()) ASSERT_TRUE(r->AddNode(node).ok());
  EXPECT_EQ(r->AddNode(state.nodes(0)).code(), absl::StatusCode::kInvalidArgument);
  absl::StatusOr<PlaceMemory> restored = std::move(*r).Finish();
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(Bytes(*restored), Bytes(m));
  EXPECT_EQ(restored->Recognize(MakePlace(4, {10}, 31))->path.size(),
            m.Recognize(MakePlace(4, {10}, 31))->path.size());

  r = PlaceMemory::Restorer::Begin(state);
  ASSERT_TRUE(r.ok());
  for (int i = 0; i + 1 < state.places_size(); ++i) ASSERT_TRUE(r->AddPlace(state.places(i)).ok());
  EXPECT_EQ(std::move(*r).Finish().status().code(), absl::StatusCode::kInvalidArgument);

  // A header claiming 2^31 - 2 places is an error when the records end, not
  // an allocation of them up front.
  topos::v1::MemoryState huge = state;
  huge.set_next_place_id(std::numeric_limits<int>::max());
  r = PlaceMemory::Restorer::Begin(huge);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->AddPlace(state.places(0)).ok());
  EXPECT_EQ(std::move(*r).Finish().status().code(), absl::StatusCode::kInvalidArgument);
  huge.set_next_place_id(uint64_t{1} << 40);
  EXPECT_EQ(PlaceMemory::Restorer::Begin(huge).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(PlaceMemoryTest, RecognizeChangesNothing) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 5);
  const std::string before = Bytes(m);
  const int64_t trainings = m.training_count();
  ASSERT_TRUE(m.Recognize(MakePlace(2, {10}, 9)).ok());
  EXPECT_EQ(Bytes(m), before);
  EXPECT_EQ(m.training_count(), trainings);
}

// Mean over the frames of `leaves`, weighted by frame count.
std::vector<double> FrameMean(const PlaceMemory& m, const std::vector<int>& leaves) {
  std::vector<double> sum(kDim, 0.0);
  int64_t count = 0;
  for (int leaf : leaves) {
    const LearnedPlace& p = m.places()[leaf];
    for (size_t i = 0; i < p.descriptors.size(); ++i) sum[i % kDim] += p.descriptors[i];
    count += p.frame_count();
  }
  for (double& v : sum) v /= static_cast<double>(count);
  return sum;
}

void ExpectNodeMeansWeighted(const PlaceMemory& m) {
  std::vector<int> all(m.size());
  for (int i = 0; i < m.size(); ++i) all[i] = i;
  const std::vector<double> expected = FrameMean(m, all);
  const TreeNode root = m.tree().root();
  ASSERT_FALSE(root.is_leaf);
  const std::span<const float> mean = m.NodeMean(root);
  for (int i = 0; i < kDim; ++i) ASSERT_NEAR(mean[i], expected[i], 1e-4) << i;
  EXPECT_EQ(m.node(root.index).frame_count, [&] {
    int64_t c = 0;
    for (const LearnedPlace& p : m.places()) c += p.frame_count();
    return c;
  }());
}

TEST(PlaceMemoryTest, NodeMeansAreFrameWeightedAndRefreshedOnMerge) {
  PlaceMemory m = NewMemory();
  ASSERT_TRUE(m.Learn(MakePlace(1, {4}, 1), "a").ok());
  ASSERT_TRUE(m.Learn(MakePlace(2, {30}, 2), "a").ok());
  ASSERT_TRUE(m.Learn(MakePlace(3, {12}, 3), "a").ok());
  ASSERT_TRUE(m.Learn(MakePlace(4, {7}, 4), "a").ok());
  ExpectNodeMeansWeighted(m);

  const std::vector<int> path = m.tree().PathToRoot(0);
  absl::StatusOr<Decision> d = m.Merge(1, MakePlace(1, {20}, 50, 500), "b");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->kind, DecisionKind::kRecognized);
  EXPECT_EQ(d->changed_places, std::vector<uint64_t>{1});
  for (int key : d->changed_nodes) {
    EXPECT_NE(std::find(path.begin(), path.end(), key), path.end()) << key;
  }
  const LearnedPlace& p = *m.place(1);
  EXPECT_EQ(p.frame_count(), 24);
  EXPECT_EQ(p.robot_ids, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(p.frame_ids.back(), 519u);
  const std::vector<double> own = FrameMean(m, {0});
  for (int i = 0; i < kDim; ++i) ASSERT_NEAR(p.mean[i], own[i], 1e-4);
  ExpectNodeMeansWeighted(m);
  // Every new frame joined exactly one subplace (an existing one or a new one).
  size_t in_subplaces = 0;
  for (const LearnedSubplace& s : p.subplaces) in_subplaces += s.frames.size();
  EXPECT_EQ(in_subplaces, 24u);
  EXPECT_EQ(p.subplaces[0].frames.front(), 0);
}

TEST(PlaceMemoryTest, MergeAddsUnmatchedSubplaces) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 4);
  // Place 2 seen again with a brand-new view (a far subplace offset).
  DetectedPlace again = MakePlace(2, {10}, 60, 900);
  DetectedPlace other = MakePlace(2000, {6}, 61);
  for (size_t i = 0; i < other.descriptors.size(); ++i) {
    again.descriptors.push_back(other.descriptors[i]);
    again.frame_ids.push_back(1000 + i);
  }
  Subplace extra;
  for (int i = 0; i < 6; ++i) extra.members.push_back(10 + i);
  again.subplaces.push_back(extra);
  absl::StatusOr<Decision> d = m.Merge(2, again, "robot-b");
  ASSERT_TRUE(d.ok()) << d.status();
  const LearnedPlace& p = *m.place(2);
  // The far view cannot match the learned subplace: it is a new subplace.
  ASSERT_GE(p.subplaces.size(), 2u);
  EXPECT_EQ(p.subplaces.back().frames, (std::vector<int>{20, 21, 22, 23, 24, 25}));
  size_t in_subplaces = 0;
  for (const LearnedSubplace& s : p.subplaces) in_subplaces += s.frames.size();
  EXPECT_EQ(in_subplaces, 26u);
  EXPECT_EQ(p.subplaces[0].frames.size() % 10, 0u);
  EXPECT_EQ(m.Merge(42, again, "x").status().code(), absl::StatusCode::kNotFound);
}

TEST(PlaceMemoryTest, LearningRetrainsOnlyThePathThatChanged) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 10);
  std::vector<FrameSvm> before;
  for (int k = 0; k < m.tree().internal_count(); ++k) before.push_back(m.node(k).model);
  const int64_t trainings = m.training_count();
  absl::StatusOr<Decision> d = m.Learn(MakePlace(11, {10}, 11), "robot-a");
  ASSERT_TRUE(d.ok());
  const std::vector<int> path = m.tree().PathToRoot(10);
  EXPECT_EQ(d->changed_nodes, path);
  // Small nodes hold fewer frames than the cap, so every path node's sample
  // changed: one training per path node plus the leaf (its single subplace
  // shares the leaf's model).
  EXPECT_EQ(m.training_count() - trainings, 1 + static_cast<int64_t>(path.size()));
  for (int k = 0; k < static_cast<int>(before.size()); ++k) {
    if (std::find(path.begin(), path.end(), k) == path.end()) {
      EXPECT_EQ(m.node(k).model, before[k]) << "node " << k << " off the path was retrained";
    }
  }
}

TEST(PlaceMemoryTest, CappedSamplesSkipRetrainingUnchangedNodes) {
  PlaceMemoryOptions options = TestOptions();
  options.max_training_vectors = 8;
  PlaceMemory m = NewMemory(options);
  int64_t skipped = 0;
  for (int s = 1; s <= 30; ++s) {
    const int64_t t = m.training_count();
    absl::StatusOr<Decision> d = m.Learn(MakePlace(s, {6}, s), "a");
    ASSERT_TRUE(d.ok());
    skipped += 1 + static_cast<int64_t>(d->changed_nodes.size()) - (m.training_count() - t);
  }
  EXPECT_GT(skipped, 0) << "with an 8-frame cap some large nodes keep their sample";
  for (int k = 0; k < m.tree().internal_count(); ++k) {
    EXPECT_LE(m.node(k).sample.size(), 8u);
    EXPECT_LE(m.node(k).model.support.size(), 8u);
  }
}

TEST(PlaceMemoryTest, BadInputIsRejectedAndChangesNothing) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 3);
  const std::string before = Bytes(m);
  auto expect_rejected = [&](const DetectedPlace& p, const std::string& field) {
    for (int op = 0; op < 3; ++op) {
      absl::Status s = op == 0   ? m.Recognize(p).status()
                       : op == 1 ? m.Observe(p, "x").status()
                                 : m.Merge(1, p, "x").status();
      EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << field;
      EXPECT_NE(s.message().find(field), std::string::npos) << s;
    }
    EXPECT_EQ(Bytes(m), before) << field;
  };
  const DetectedPlace good = MakePlace(5, {6}, 1);
  DetectedPlace p = good;
  p.descriptors[2].pop_back();
  expect_rejected(p, "descriptors[2]");
  p = good;
  p.descriptors[1][7] = std::nanf("");
  expect_rejected(p, "descriptors[1][7]");
  p = good;
  p.descriptors[0][0] = std::numeric_limits<float>::infinity();
  expect_rejected(p, "descriptors[0][0]");
  expect_rejected(DetectedPlace{}, "descriptors");
  p = good;
  p.subplaces[0].members.push_back(6);
  expect_rejected(p, "subplaces[0].members[6]");
  p = good;
  p.subplaces[0].members = {0, 2, 2};
  expect_rejected(p, "subplaces[0].members");
  p = good;
  p.subplaces.push_back({});
  expect_rejected(p, "subplaces[1].members");
  p = good;
  p.frame_ids.pop_back();
  expect_rejected(p, "frame_ids");
  p = good;
  p.mean.assign(3, 1.0f);
  expect_rejected(p, "mean");
}

std::vector<DetectedPlace> Stream() {
  std::vector<DetectedPlace> s;
  for (int i = 0; i < 14; ++i) {
    const uint32_t seed = i < 9 ? i + 1 : (i % 3) + 2;  // revisits at the end
    s.push_back(MakePlace(seed, i % 4 == 0 ? std::vector<int>{7, 7} : std::vector<int>{9}, 500 + i,
                          100 * i));
  }
  return s;
}

TEST(PlaceMemoryTest, ReplayIsDeterministic) {
  PlaceMemory a = NewMemory();
  PlaceMemory b = NewMemory();
  int recognised = 0;
  for (const DetectedPlace& p : Stream()) {
    absl::StatusOr<Decision> da = a.Observe(p, "r");
    absl::StatusOr<Decision> db = b.Observe(p, "r");
    ASSERT_TRUE(da.ok() && db.ok());
    EXPECT_EQ(da->kind, db->kind);
    EXPECT_EQ(da->place_id, db->place_id);
    EXPECT_EQ(da->score, db->score);
    EXPECT_EQ(da->changed_nodes, db->changed_nodes);
    recognised += da->kind == DecisionKind::kRecognized ? 1 : 0;
  }
  EXPECT_EQ(recognised, 5) << "the five revisits are recognised";
  EXPECT_EQ(Bytes(a), Bytes(b));
}

TEST(PlaceMemoryTest, RestoredMemoryMakesIdenticalDecisions) {
  const std::vector<DetectedPlace> stream = Stream();
  PlaceMemory original = NewMemory();
  for (int i = 0; i < 9; ++i) ASSERT_TRUE(original.Observe(stream[i], "r").ok());
  std::string bytes;
  ASSERT_TRUE(original.ToProto().SerializeToString(&bytes));
  topos::v1::MemoryState parsed;
  ASSERT_TRUE(parsed.ParseFromString(bytes));
  absl::StatusOr<PlaceMemory> restored = PlaceMemory::FromProto(parsed);
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(Bytes(*restored), bytes);
  for (size_t i = 9; i < stream.size(); ++i) {
    absl::StatusOr<Decision> a = original.Observe(stream[i], "r");
    absl::StatusOr<Decision> b = restored->Observe(stream[i], "r");
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->kind, b->kind);
    EXPECT_EQ(a->place_id, b->place_id);
    EXPECT_EQ(a->subplace, b->subplace);
    EXPECT_EQ(a->score, b->score);
  }
  EXPECT_EQ(Bytes(original), Bytes(*restored));
  // Per-record accessors are the pieces of ToProto.
  const topos::v1::MemoryState whole = original.ToProto();
  EXPECT_EQ(original.PlaceRecord(2)->SerializeAsString(), whole.places(1).SerializeAsString());
  EXPECT_EQ(original.NodeRecord(3)->SerializeAsString(), whole.nodes(3).SerializeAsString());
  EXPECT_EQ(original.PlaceRecord(99).status().code(), absl::StatusCode::kNotFound);
}

TEST(PlaceMemoryTest, CorruptStateIsRejected) {
  PlaceMemory m = NewMemory();
  LearnSeeds(m, 5);
  const topos::v1::MemoryState good = m.ToProto();
  auto expect_bad = [](const topos::v1::MemoryState& s, const std::string& field) {
    absl::StatusOr<PlaceMemory> r = PlaceMemory::FromProto(s);
    ASSERT_FALSE(r.ok()) << field;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(field), std::string::npos) << r.status();
  };
  topos::v1::MemoryState s = good;
  s.set_format_version(7);
  expect_bad(s, "format_version");
  s = good;
  s.mutable_options()->set_svm_nu(0.0);
  expect_bad(s, "nu");
  s = good;
  s.mutable_nodes(1)->set_pointer(0);
  expect_bad(s, "nodes");
  s = good;
  s.mutable_nodes(2)->set_pointer(1u << 31);
  expect_bad(s, "nodes");
  s = good;
  s.mutable_places(2)->mutable_model()->mutable_support_vectors(0)->set_frame(999);
  expect_bad(s, "places[2].model");
  s = good;
  s.mutable_nodes(0)->mutable_model()->mutable_support_vectors(0)->set_leaf(77);
  expect_bad(s, "nodes[0].model");
  s = good;
  s.mutable_places(1)->mutable_frames(3)->set_values(5, std::nanf(""));
  expect_bad(s, "places[1].frames[3]");
  s = good;
  s.mutable_places(0)->mutable_subplaces(0)->add_frames(3);
  expect_bad(s, "places[0].subplaces[0].frames");
  s = good;
  s.mutable_places()->RemoveLast();
  expect_bad(s, "next_place_id");
  s = good;
  s.mutable_places(4)->mutable_anchor_mean()->RemoveLast();
  expect_bad(s, "places[4].anchor_mean");
  s = good;
  s.mutable_places(1)->mutable_model()->add_coefficients(1.0);
  expect_bad(s, "places[1].model");
  // Truncated bytes either fail to parse or fail validation; never crash.
  const std::string bytes = good.SerializeAsString();
  for (size_t cut : {bytes.size() / 3, bytes.size() / 2, bytes.size() - 5}) {
    topos::v1::MemoryState t;
    if (t.ParseFromString(bytes.substr(0, cut))) {
      EXPECT_FALSE(PlaceMemory::FromProto(t).ok());
    }
  }
}

TEST(PlaceMemoryTest, BulkLearnEqualsSuccessiveLearns) {
  std::vector<DetectedPlace> places;
  for (int s = 1; s <= 12; ++s)
    places.push_back(MakePlace(s, s % 3 ? std::vector<int>{8} : std::vector<int>{5, 5}, s));
  PlaceMemory sequential = NewMemory();
  for (const DetectedPlace& p : places) ASSERT_TRUE(sequential.Learn(p, "bulk").ok());
  PlaceMemory bulk = NewMemory();
  const SlinkHierarchy hierarchy = sequential.tree().slink();
  ASSERT_TRUE(bulk.BulkLearn(places, "bulk", &hierarchy).ok());
  EXPECT_EQ(Bytes(bulk), Bytes(sequential));
  PlaceMemory plain = NewMemory();
  ASSERT_TRUE(plain.BulkLearn(places, "bulk").ok());
  EXPECT_EQ(Bytes(plain), Bytes(sequential));
  // A bad place anywhere rejects the whole batch.
  places[5].descriptors[0].clear();
  PlaceMemory rejected = NewMemory();
  absl::Status s = rejected.BulkLearn(places, "bulk");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("places[5]"), std::string::npos) << s;
  EXPECT_EQ(rejected.size(), 0);
}

TEST(PlaceMemoryTest, LargeMemoriesUseConfirmedCandidateSearch) {
  PlaceMemoryOptions options = TestOptions();
  options.exact_walk_max_places = 8;
  // Leaf votes of 8-frame synthetic places sit near 0.5; this test is about
  // the candidate search and its confirmation, not the vote level.
  options.recognition_threshold = 1.3;
  PlaceMemory m = NewMemory(options);
  for (int s = 1; s <= 40; ++s) ASSERT_TRUE(m.Learn(MakePlace(s, {8}, s), "a").ok());
  for (int s : {3, 17, 40}) {
    absl::StatusOr<Recognition> r = m.Recognize(MakePlace(s, {8}, 1000 + s));
    ASSERT_TRUE(r.ok());
    EXPECT_TRUE(r->used_candidate_search);
    ASSERT_TRUE(r->recognized) << s << PathString(*r);
    EXPECT_EQ(r->place_id, static_cast<uint64_t>(s));
    EXPECT_EQ(r->path.back().node, TreeNode::Leaf(s - 1));
  }
  absl::StatusOr<Recognition> far = m.Recognize(MakePlace(4242, {8}, 1));
  ASSERT_TRUE(far.ok());
  EXPECT_FALSE(far->recognized);
}

// Real bubble descriptors (GardensPoint day_right): the default SVM options
// accept held-out frames of the same place and reject other places. This is
// the check behind the ν = 0.1 default (ν = 0.9 votes about 0.1 here).
TEST(PlaceMemoryTest, DefaultVotesOnRealDescriptors) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  absl::StatusOr<std::unique_ptr<BubbleDescriptor>> extractor = BubbleDescriptor::Create({});
  ASSERT_TRUE(extractor.ok()) << extractor.status();
  const std::vector<std::filesystem::path> files = testing::ListImages(gp / "day_right");
  ASSERT_GE(files.size(), 120u);
  auto place = [&](int first, int count) {
    DetectedPlace d;
    Subplace all;
    for (int i = 0; i < count; ++i) {
      const cv::Mat frame = cv::imread(files[first + i].string(), cv::IMREAD_UNCHANGED);
      FrameFeatures f;
      EXPECT_TRUE((*extractor)->Compute(frame, &f).ok());
      all.members.push_back(i);
      d.frame_ids.push_back(first + i);
      d.descriptors.push_back(f.descriptor);
    }
    d.subplaces.push_back(all);
    return d;
  };
  // Even frames of 0..15 are learned, odd frames are the revisit.
  const DetectedPlace a = place(0, 16);
  DetectedPlace learned, revisit;
  for (int i = 0; i < 16; ++i) {
    DetectedPlace& dst = i % 2 == 0 ? learned : revisit;
    dst.frame_ids.push_back(a.frame_ids[i]);
    dst.descriptors.push_back(a.descriptors[i]);
  }
  PlaceMemoryOptions options;
  options.min_places_for_recognition = 1;
  PlaceMemory m = NewMemory(options);
  ASSERT_TRUE(m.Learn(learned, "day").ok());
  absl::StatusOr<Recognition> same = m.Recognize(revisit);
  absl::StatusOr<Recognition> other = m.Recognize(place(100, 8));
  ASSERT_TRUE(same.ok() && other.ok());
  ASSERT_EQ(same->path.size(), 1u);
  ASSERT_EQ(other->path.size(), 1u);
  std::printf("real descriptors: g(same place) = %.3f, g(other place) = %.3f\n",
              same->path[0].score, other->path[0].score);
  EXPECT_TRUE(same->recognized);
  EXPECT_GT(same->path[0].score, 1.8);
  EXPECT_FALSE(other->recognized);
  EXPECT_LT(other->path[0].score, 1.5);
}

}  // namespace
}  // namespace topos
