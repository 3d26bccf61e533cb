// PlaceMemory's learning and merging: new leaves, merged places, the bottom-K
// training samples and the models of every node they change
// (core/place_memory.h, "Large memories").
// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/place_memory.h"
#include "core/place_memory_query.h"

namespace topos {
namespace {

uint64_t Mix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t Priority(FrameRef r) { return Mix64((uint64_t{r.leaf} << 32) | r.frame); }

bool PriorityLess(FrameRef a, FrameRef b) {
  const uint64_t pa = Priority(a);
  const uint64_t pb = Priority(b);
  if (pa != pb) return pa < pb;
  return a.leaf != b.leaf ? a.leaf < b.leaf : a.frame < b.frame;
}

// The first k of the priority-ordered union of two priority-ordered samples,
// exactly std::merge(a, b, PriorityLess) cut to k, with each priority hashed
// once.
void MergeBottomK(const std::vector<FrameRef>& a, const std::vector<FrameRef>& b, int k,
                  std::vector<FrameRef>* out) {
  out->clear();
  const size_t limit = std::min(static_cast<size_t>(k), a.size() + b.size());
  size_t i = 0, j = 0;
  uint64_t pa = i < a.size() ? Priority(a[i]) : 0;
  uint64_t pb = j < b.size() ? Priority(b[j]) : 0;
  while (out->size() < limit) {
    // std::merge takes from b only if b's head is strictly smaller.
    const bool take_b =
        i == a.size() ||
        (j < b.size() &&
         (pb < pa || (pb == pa &&
                      (b[j].leaf != a[i].leaf ? b[j].leaf < a[i].leaf : b[j].frame < a[i].frame))));
    if (take_b) {
      out->push_back(b[j]);
      if (++j < b.size()) pb = Priority(b[j]);
    } else {
      out->push_back(a[i]);
      if (++i < a.size()) pa = Priority(a[i]);
    }
  }
}

// out[i] = float(wa·a[i] + wb·b[i]) with the product wb·b[i] rounded and the
// other fused (what the compiler emitted for the plain loop on this build, so
// node means keep their bits), eight values at a time where AVX-512 exists.
void WeightedMean(std::span<const float> a, double wa, std::span<const float> b, double wb,
                  float* out) {
  const size_t n = a.size();
  size_t i = 0;
#if defined(__AVX512F__)
  const __m512d va = _mm512_set1_pd(wa);
  const __m512d vb = _mm512_set1_pd(wb);
  for (; i + 8 <= n; i += 8) {
    const __m512d x = _mm512_cvtps_pd(_mm256_loadu_ps(a.data() + i));
    const __m512d y = _mm512_cvtps_pd(_mm256_loadu_ps(b.data() + i));
    _mm256_storeu_ps(out + i, _mm512_cvtpd_ps(_mm512_fmadd_pd(va, x, _mm512_mul_pd(vb, y))));
  }
#endif
  for (; i < n; ++i) {
    out[i] = static_cast<float>(std::fma(wa, static_cast<double>(a[i]), wb * b[i]));
  }
}

std::vector<FrameRef> BottomK(std::vector<FrameRef> refs, int k) {
  std::sort(refs.begin(), refs.end(), PriorityLess);
  if (static_cast<int>(refs.size()) > k) refs.resize(k);
  return refs;
}
}  // namespace

std::vector<FrameRef> PlaceMemory::LeafSample(int leaf) const {
  std::vector<FrameRef> refs;
  for (int f = 0; f < places_[leaf].frame_count(); ++f) {
    refs.push_back({static_cast<uint32_t>(leaf), static_cast<uint32_t>(f)});
  }
  return BottomK(std::move(refs), options_.max_training_vectors);
}

std::vector<FrameRef> PlaceMemory::SubplaceSample(int leaf, int subplace) const {
  std::vector<FrameRef> refs;
  for (int f : places_[leaf].subplaces[subplace].frames) {
    refs.push_back({static_cast<uint32_t>(leaf), static_cast<uint32_t>(f)});
  }
  return BottomK(std::move(refs), options_.max_training_vectors);
}

const std::vector<FrameRef>& PlaceMemory::SampleOf(TreeNode node) const {
  return node.is_leaf ? leaf_samples_[node.index] : nodes_[node.index].sample;
}

FrameSvm PlaceMemory::Train(const std::vector<FrameRef>& sample) {
  FrameSvm out;
  if (sample.empty()) return out;
  absl::StatusOr<OneClassSvmModel> model = TrainOneClassSvm(GatherScaled(sample), options_.svm);
  if (!model.ok()) {
    // Inputs are validated and finite and the options were validated, so a
    // failure here is a broken invariant, not bad input.
    std::fprintf(stderr, "PlaceMemory: SVM training failed: %s\n",
                 std::string(model.status().message()).c_str());
    std::abort();
  }
  ++training_count_;
  for (int i : model->support_indices) out.support.push_back(sample[i]);
  out.coefficients = std::move(model->coefficients);
  out.rho = model->rho;
  return out;
}

void PlaceMemory::RefreshLeafModels(int leaf, const std::vector<int>& changed_subplaces,
                                    bool force) {
  std::vector<FrameRef> sample = LeafSample(leaf);
  LearnedPlace& p = places_[leaf];
  if (force || sample != leaf_samples_[leaf]) {
    leaf_samples_[leaf] = std::move(sample);
    p.model = Train(leaf_samples_[leaf]);
  }
  for (int s : changed_subplaces) {
    const std::vector<FrameRef> sub_sample = SubplaceSample(leaf, s);
    // A subplace with the same sample as its place shares the place's model
    // (the common single-subplace case): same data, same model.
    p.subplaces[s].model = sub_sample == leaf_samples_[leaf] ? p.model : Train(sub_sample);
  }
}

std::vector<FrameRef> PlaceMemory::DeriveInternal(int key) {
  const auto [left, right] = tree_.Children(key);
  std::vector<FrameRef> sample;
  DeriveInternal(key, left, right, &sample);
  return sample;
}

void PlaceMemory::DeriveInternal(int key, TreeNode left, TreeNode right,
                                 std::vector<FrameRef>* sample) {
  InternalNode& node = nodes_[key];
  const int d = options_.descriptor_length;
  const int64_t count_left = FrameCountOf(left);
  const int64_t count_right = FrameCountOf(right);
  node.frame_count = count_left + count_right;
  node.mean.resize(d);
  const double wl = static_cast<double>(count_left) / static_cast<double>(node.frame_count);
  const double wr = static_cast<double>(count_right) / static_cast<double>(node.frame_count);
  WeightedMean(NodeMean(left), wl, NodeMean(right), wr, node.mean.data());
  MergeBottomK(SampleOf(left), SampleOf(right), options_.max_training_vectors, sample);
}

bool PlaceMemory::RefreshInternal(int key, bool force, int* budget) {
  const auto [left, right] = tree_.Children(key);
  return RefreshInternal(key, left, right, force, budget);
}

bool PlaceMemory::RefreshInternal(int key, TreeNode left, TreeNode right, bool force,
                                  int* budget) {
  std::vector<FrameRef>& sample = scratch_.sample;
  DeriveInternal(key, left, right, &sample);
  InternalNode& node = nodes_[key];
  if (!force && sample == node.sample) return false;
  node.sample = sample;
  if (*budget == 0) {
    // Rule 2: the old model stays until the node's turn comes.
    if (!node.stale) pending_.insert(key);
    node.stale = true;
    return true;
  }
  if (*budget > 0) --*budget;
  node.model = Train(node.sample);
  if (node.stale) pending_.erase(key);
  node.stale = false;
  return true;
}

std::vector<int> PlaceMemory::RetrainPending(int max_nodes) {
  std::vector<int> retrained;
  while (!pending_.empty() && max_nodes != 0) {
    const int key = *pending_.begin();
    pending_.erase(pending_.begin());
    InternalNode& node = nodes_[key];
    node.model = Train(node.sample);
    node.stale = false;
    retrained.push_back(key);
    if (max_nodes > 0) --max_nodes;
  }
  return retrained;
}

absl::Status PlaceMemory::SetNodeRetrainBudget(int budget) {
  PlaceMemoryOptions options = options_;
  options.node_retrain_budget = budget;
  TOPOS_RETURN_IF_ERROR(options.Validate());
  options_ = options;
  return absl::OkStatus();
}

void PlaceMemory::SpendBudgetOnPending(int budget, std::vector<int>* changed) {
  if (pending_.empty() || budget == 0) return;
  const std::vector<int> retrained = RetrainPending(budget);
  std::vector<int> listed = *changed;
  std::sort(listed.begin(), listed.end());
  for (int key : retrained) {
    if (!std::binary_search(listed.begin(), listed.end(), key)) changed->push_back(key);
  }
}

void PlaceMemory::PrefetchStructs(int key, TreeNode left) const {
  __builtin_prefetch(&nodes_[key], 1);
  __builtin_prefetch(left.is_leaf ? static_cast<const void*>(&places_[left.index])
                                  : static_cast<const void*>(&nodes_[left.index]));
  if (left.is_leaf) __builtin_prefetch(&leaf_samples_[left.index]);
}

void PlaceMemory::PrefetchData(int key, TreeNode left) const {
  auto prefetch_range = [](const void* data, size_t bytes, int write) {
    const char* p = static_cast<const char*>(data);
    for (size_t offset = 0; offset < bytes; offset += 64) {
      if (write) {
        __builtin_prefetch(p + offset, 1);
      } else {
        __builtin_prefetch(p + offset, 0);
      }
    }
  };
  const std::span<const float> mean = NodeMean(left);
  prefetch_range(mean.data(), mean.size_bytes(), 0);
  const std::vector<FrameRef>& sample = SampleOf(left);
  prefetch_range(sample.data(), sample.size() * sizeof(FrameRef), 0);
  const InternalNode& node = nodes_[key];
  prefetch_range(node.mean.data(), node.mean.size() * sizeof(float), 1);
  prefetch_range(node.sample.data(), node.sample.size() * sizeof(FrameRef), 0);
}

void PlaceMemory::FreezeScale(const Query& query) {
  if (scale_frozen_) return;
  scale_low_ = query.min_value;
  scale_high_ = query.max_value;
  if (!(scale_high_ - scale_low_ > 0.0)) scale_high_ = scale_low_ + 1.0;
  scale_frozen_ = true;
}

// Adds the place's record, sample and models (not the tree).
static LearnedPlace MakePlace(uint64_t id, int leaf, const DetectedPlace& place,
                              const std::vector<float>& mean, int d, std::string_view robot_id) {
  LearnedPlace p;
  p.id = id;
  p.leaf = leaf;
  p.frame_ids = place.frame_ids;
  p.descriptors.resize(place.descriptors.size() * d);
  for (size_t i = 0; i < place.descriptors.size(); ++i) {
    std::copy(place.descriptors[i].begin(), place.descriptors[i].end(),
              p.descriptors.begin() + i * d);
  }
  p.mean = mean;
  p.robot_ids.emplace_back(robot_id);
  return p;
}

Decision PlaceMemory::LearnQuery(const Query& query, std::string_view robot_id) {
  FreezeScale(query);
  const int leaf = size();
  const int d = options_.descriptor_length;
  LearnedPlace p =
      MakePlace(static_cast<uint64_t>(leaf) + 1, leaf, *query.place, query.mean, d, robot_id);
  std::vector<int> all_subplaces;
  for (const Query::Sub& s : query.subs) {
    all_subplaces.push_back(static_cast<int>(p.subplaces.size()));
    p.subplaces.push_back({s.members, s.mean, {}});
  }
  places_.push_back(std::move(p));
  leaf_samples_.emplace_back();
  RefreshLeafModels(leaf, all_subplaces, /*force=*/true);

  Decision decision;
  decision.kind = DecisionKind::kLearned;
  decision.place_id = places_[leaf].id;
  decision.subplace = 0;
  decision.changed_places.push_back(decision.place_id);
  decision.changed_nodes = tree_.AddLeaf(places_[leaf].mean);
  nodes_.resize(tree_.internal_count());
  // Bottom-up, so each node sees its children's fresh state; the new leaf
  // leads exactly these nodes, so each one's right child is the one below it
  // (PlaceTree::AddLeaf). A node whose sample did not change keeps its
  // model: same data, same model.
  // The path is thousands of nodes long in a 100 000-place tree and each
  // step reads the other child's mean and sample from a random place in
  // memory, so the loop is bound by cache misses: the left children are
  // found in one pass (independent loads overlap) and each step prefetches
  // the data of the steps ahead.
  const std::vector<int>& path = decision.changed_nodes;
  std::vector<TreeNode>& lefts = scratch_.lefts;
  lefts.clear();
  for (int key : path) lefts.push_back(tree_.LeftChild(key));
  constexpr size_t kStructsAhead = 8;
  constexpr size_t kDataAhead = 3;
  int budget = options_.node_retrain_budget;
  for (size_t j = 0; j < path.size(); ++j) {
    if (j + kStructsAhead < path.size()) {
      PrefetchStructs(path[j + kStructsAhead], lefts[j + kStructsAhead]);
    }
    if (j + kDataAhead < path.size()) PrefetchData(path[j + kDataAhead], lefts[j + kDataAhead]);
    const TreeNode right = j == 0 ? TreeNode::Leaf(leaf) : TreeNode::Internal(path[j - 1]);
    RefreshInternal(path[j], lefts[j], right, /*force=*/false, &budget);
  }
  SpendBudgetOnPending(budget, &decision.changed_nodes);
  index_.Add(places_[leaf].mean);
  return decision;
}

Decision PlaceMemory::MergeQuery(int leaf, const Query& query, std::string_view robot_id) {
  LearnedPlace& p = places_[leaf];
  const int d = options_.descriptor_length;
  const int base = p.frame_count();
  const DetectedPlace& in = *query.place;
  p.frame_ids.insert(p.frame_ids.end(), in.frame_ids.begin(), in.frame_ids.end());
  for (const std::vector<float>& x : in.descriptors) {
    p.descriptors.insert(p.descriptors.end(), x.begin(), x.end());
  }
  if (std::find(p.robot_ids.begin(), p.robot_ids.end(), robot_id) == p.robot_ids.end()) {
    p.robot_ids.emplace_back(robot_id);
  }
  // Match every query subplace against the subplaces as they were before this
  // merge, then apply.
  const int learned_subplaces = static_cast<int>(p.subplaces.size());
  std::vector<std::vector<double>> learned_z;
  for (int l = 0; l < learned_subplaces; ++l) {
    learned_z.push_back(StandardizeForCorrelation(p.subplaces[l].mean));
  }
  std::vector<int> target(query.subs.size(), -1);
  for (size_t j = 0; j < query.subs.size(); ++j) {
    double best = options_.recognition_threshold;
    for (int l = 0; l < learned_subplaces; ++l) {
      const double s =
          SubplaceScore(query, static_cast<int>(j), p.subplaces[l].mean, learned_z[l],
                        p.subplaces[l].model);
      if (s > best) {
        best = s;
        target[j] = l;
      }
    }
  }
  std::vector<int> changed_subplaces;
  for (size_t j = 0; j < query.subs.size(); ++j) {
    std::vector<int> frames;
    for (int m : query.subs[j].members) frames.push_back(base + m);
    int l = target[j];
    if (l < 0) {
      l = static_cast<int>(p.subplaces.size());
      p.subplaces.push_back({{}, {}, {}});
    }
    std::vector<int>& dst = p.subplaces[l].frames;
    dst.insert(dst.end(), frames.begin(), frames.end());
    if (std::find(changed_subplaces.begin(), changed_subplaces.end(), l) ==
        changed_subplaces.end()) {
      changed_subplaces.push_back(l);
    }
  }
  std::sort(changed_subplaces.begin(), changed_subplaces.end());
  p.mean = MeanOfFrames(p.descriptors, d, AllFrames(p.frame_count()));
  for (int l : changed_subplaces) {
    p.subplaces[l].mean = MeanOfFrames(p.descriptors, d, p.subplaces[l].frames);
  }
  RefreshLeafModels(leaf, changed_subplaces, /*force=*/false);

  Decision decision;
  decision.kind = DecisionKind::kRecognized;
  decision.place_id = p.id;
  decision.changed_places.push_back(p.id);
  int budget = options_.node_retrain_budget;
  for (int key : tree_.PathToRoot(leaf)) {
    if (RefreshInternal(key, /*force=*/false, &budget)) decision.changed_nodes.push_back(key);
  }
  SpendBudgetOnPending(budget, &decision.changed_nodes);
  index_.Update(leaf, places_[leaf].mean);
  return decision;
}


absl::Status PlaceMemory::BulkLearn(const std::vector<DetectedPlace>& places,
                                    std::string_view robot_id, const SlinkHierarchy* hierarchy) {
  std::vector<Query> queries;
  queries.reserve(places.size());
  for (size_t i = 0; i < places.size(); ++i) {
    absl::StatusOr<Query> q = PrepareQuery(places[i]);
    if (!q.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("places[", i, "]: ", q.status().message()));
    }
    queries.push_back(*std::move(q));
  }
  if (hierarchy == nullptr) {
    for (const Query& q : queries) LearnQuery(q, robot_id);
    RetrainPending(-1);
    return absl::OkStatus();
  }
  if (size() != 0)
    return absl::FailedPreconditionError("BulkLearn with a hierarchy needs an empty memory");
  if (hierarchy->size() != static_cast<int>(places.size())) {
    return absl::InvalidArgumentError(absl::StrCat("hierarchy has ", hierarchy->size(),
                                                   " points for ", places.size(), " places"));
  }
  if (queries.empty()) return absl::OkStatus();
  const int d = options_.descriptor_length;
  FreezeScale(queries[0]);
  std::vector<float> anchors;
  anchors.reserve(queries.size() * d);
  for (const Query& q : queries) {
    const int leaf = size();
    LearnedPlace p =
        MakePlace(static_cast<uint64_t>(leaf) + 1, leaf, *q.place, q.mean, d, robot_id);
    std::vector<int> all_subplaces;
    for (const Query::Sub& s : q.subs) {
      all_subplaces.push_back(static_cast<int>(p.subplaces.size()));
      p.subplaces.push_back({s.members, s.mean, {}});
    }
    places_.push_back(std::move(p));
    leaf_samples_.emplace_back();
    RefreshLeafModels(leaf, all_subplaces, /*force=*/true);
    anchors.insert(anchors.end(), q.mean.begin(), q.mean.end());
    index_.Add(q.mean);
  }
  TOPOS_ASSIGN_OR_RETURN(tree_, PlaceTree::FromArrays(d, std::move(anchors), hierarchy->pointer(),
                                                      hierarchy->height()));
  nodes_.assign(tree_.internal_count(), InternalNode{});
  int unlimited = -1;
  for (int key : tree_.BottomUpOrder()) RefreshInternal(key, /*force=*/false, &unlimited);
  return absl::OkStatus();
}

}  // namespace topos
