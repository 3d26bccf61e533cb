// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/place_memory.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif
#include <utility>

#include "Eigen/Core"
#include "absl/strings/str_cat.h"
#include "core/shifted_correlation.h"
#include "base/status_macros.h"

namespace topos {

// A validated DetectedPlace with everything recognition needs precomputed.
struct PlaceMemory::Query {
  const DetectedPlace* place = nullptr;
  std::vector<float> mean;  // of all frames
  struct Sub {
    std::vector<int> members;
    double weight = 0.0;  // |D_j| / Σ|D_j|
    std::vector<float> mean;
    std::vector<double> z;  // standardised mean
    int offset = 0;         // first column in `scaled`
  };
  std::vector<Sub> subs;
  // Scaled frames of every subplace, subplace after subplace.
  Eigen::MatrixXd scaled;
  float min_value = 0.0f;
  float max_value = 0.0f;
};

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

absl::Status CheckVector(std::span<const float> v, int length, bool allow_empty,
                         const std::string& field) {
  if (v.empty() && allow_empty) return absl::OkStatus();
  if (static_cast<int>(v.size()) != length) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " has ", v.size(), " values, want ", length));
  }
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      return absl::InvalidArgumentError(absl::StrCat(field, "[", i, "] is not finite"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<float> PlaceMemory::MeanOfFrames(const std::vector<float>& descriptors, int dimension,
                                             std::span<const int> frames) {
  std::vector<double> sum(dimension, 0.0);
  for (int f : frames) {
    const float* x = descriptors.data() + static_cast<size_t>(f) * dimension;
    for (int i = 0; i < dimension; ++i) sum[i] += x[i];
  }
  std::vector<float> mean(dimension);
  const double inv = frames.empty() ? 0.0 : 1.0 / static_cast<double>(frames.size());
  for (int i = 0; i < dimension; ++i) mean[i] = static_cast<float>(sum[i] * inv);
  return mean;
}

namespace {

std::vector<int> AllFrames(int count) {
  std::vector<int> all(count);
  for (int i = 0; i < count; ++i) all[i] = i;
  return all;
}

}  // namespace

absl::Status PlaceMemoryOptions::Validate() const {
  if (!std::isfinite(recognition_threshold)) {
    return absl::InvalidArgumentError("recognition_threshold must be finite");
  }
  if (absl::Status s = svm.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("svm.", s.message()));
  }
  auto positive = [](int v, const char* name) {
    return v > 0 ? absl::OkStatus()
                 : absl::InvalidArgumentError(absl::StrCat(name, " must be > 0, got ", v));
  };
  TOPOS_RETURN_IF_ERROR(positive(min_places_for_recognition, "min_places_for_recognition"));
  TOPOS_RETURN_IF_ERROR(positive(max_training_vectors, "max_training_vectors"));
  TOPOS_RETURN_IF_ERROR(positive(exact_walk_max_places, "exact_walk_max_places"));
  TOPOS_RETURN_IF_ERROR(positive(candidate_count, "candidate_count"));
  TOPOS_RETURN_IF_ERROR(positive(verified_candidates, "verified_candidates"));
  TOPOS_RETURN_IF_ERROR(positive(projection_dimension, "projection_dimension"));
  TOPOS_RETURN_IF_ERROR(positive(descriptor_length, "descriptor_length"));
  if (confirm_levels < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("confirm_levels must be >= 0, got ", confirm_levels));
  }
  if (verified_candidates > candidate_count) {
    return absl::InvalidArgumentError("verified_candidates must be <= candidate_count");
  }
  if (max_training_vectors > 4096) {
    return absl::InvalidArgumentError("max_training_vectors must be <= 4096");
  }
  if (rule != RecognitionRule::kTreeWalk && rule != RecognitionRule::kBestPlace) {
    return absl::InvalidArgumentError(
        absl::StrCat("rule ", static_cast<int>(rule), " is not a recognition rule"));
  }
  if (!(std::isfinite(recognition_margin) && recognition_margin >= 0.0)) {
    return absl::InvalidArgumentError("recognition_margin must be finite and >= 0");
  }
  if (!(std::isfinite(sequence_margin) && sequence_margin >= 0.0 &&
        sequence_margin <= recognition_margin)) {
    return absl::InvalidArgumentError(
        "sequence_margin must be finite, >= 0 and <= recognition_margin");
  }
  if (sequence_hops < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("sequence_hops must be >= 1, got ", sequence_hops));
  }
  if (view_column_length < 0 || max_column_shift < 0) {
    return absl::InvalidArgumentError("view_column_length and max_column_shift must be >= 0");
  }
  if (max_column_shift > 0 &&
      (view_column_length == 0 || descriptor_length % view_column_length != 0 ||
       descriptor_length / view_column_length <= max_column_shift)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "max_column_shift ", max_column_shift, " needs view_column_length dividing ",
        "descriptor_length into more columns; got view_column_length ", view_column_length,
        " for descriptor_length ", descriptor_length));
  }
  return absl::OkStatus();
}

PlaceMemory::PlaceMemory(const PlaceMemoryOptions& options)
    : options_(options),
      tree_(options.descriptor_length),
      index_(options.descriptor_length, options.projection_dimension) {}

absl::StatusOr<PlaceMemory> PlaceMemory::Create(const PlaceMemoryOptions& options) {
  TOPOS_RETURN_IF_ERROR(options.Validate());
  return PlaceMemory(options);
}

const LearnedPlace* PlaceMemory::place(uint64_t place_id) const {
  // Ids are assigned 1, 2, ... in learning order, so id - 1 is the leaf.
  if (place_id == 0 || place_id > places_.size()) return nullptr;
  return &places_[place_id - 1];
}

std::span<const float> PlaceMemory::Frame(FrameRef ref) const {
  const LearnedPlace& p = places_[ref.leaf];
  const size_t d = options_.descriptor_length;
  return std::span<const float>(p.descriptors).subspan(ref.frame * d, d);
}

std::span<const float> PlaceMemory::NodeMean(TreeNode node) const {
  return node.is_leaf ? std::span<const float>(places_[node.index].mean)
                      : std::span<const float>(nodes_[node.index].mean);
}

int64_t PlaceMemory::FrameCountOf(TreeNode node) const {
  return node.is_leaf ? places_[node.index].frame_count() : nodes_[node.index].frame_count;
}

// ---- Query preparation -----------------------------------------------------

absl::StatusOr<PlaceMemory::Query> PlaceMemory::PrepareQuery(const DetectedPlace& place) const {
  const int d = options_.descriptor_length;
  const int n = static_cast<int>(place.descriptors.size());
  if (n == 0) return absl::InvalidArgumentError("descriptors: the place has no frames");
  if (place.frame_ids.size() != place.descriptors.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame_ids has ", place.frame_ids.size(), " entries for ", n, " descriptors"));
  }
  Query q;
  q.place = &place;
  q.min_value = place.descriptors[0].empty() ? 0.0f : place.descriptors[0][0];
  q.max_value = q.min_value;
  for (int i = 0; i < n; ++i) {
    TOPOS_RETURN_IF_ERROR(
        CheckVector(place.descriptors[i], d, false, absl::StrCat("descriptors[", i, "]")));
    for (float v : place.descriptors[i]) {
      q.min_value = std::min(q.min_value, v);
      q.max_value = std::max(q.max_value, v);
    }
  }
  TOPOS_RETURN_IF_ERROR(CheckVector(place.mean, d, true, "mean"));
  std::vector<std::vector<int>> members;
  if (place.subplaces.empty()) {
    members.push_back(AllFrames(n));  // documented fallback: one subplace of all frames
  }
  for (size_t j = 0; j < place.subplaces.size(); ++j) {
    const Subplace& s = place.subplaces[j];
    const std::string field = absl::StrCat("subplaces[", j, "]");
    if (s.members.empty()) return absl::InvalidArgumentError(field + ".members is empty");
    for (size_t k = 0; k < s.members.size(); ++k) {
      const int m = s.members[k];
      if (m < 0 || m >= n) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".members[", k, "] = ", m, " is outside [0, ", n, ")"));
      }
      if (k > 0 && m <= s.members[k - 1]) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".members is not strictly ascending at ", k));
      }
    }
    TOPOS_RETURN_IF_ERROR(CheckVector(s.mean, d, true, field + ".mean"));
    members.push_back(s.members);
  }

  // Means are recomputed from the descriptors (the given ones are only checked
  // for shape), so learned state never depends on a caller's rounding.
  std::vector<float> flat(static_cast<size_t>(n) * d);
  for (int i = 0; i < n; ++i)
    std::copy(place.descriptors[i].begin(), place.descriptors[i].end(),
              flat.begin() + static_cast<size_t>(i) * d);
  q.mean = MeanOfFrames(flat, d, AllFrames(n));
  int total = 0;
  for (const auto& m : members) total += static_cast<int>(m.size());
  double low = q.min_value;
  double high = q.max_value;
  if (scale_frozen_) {
    low = scale_low_;
    high = scale_high_;
  } else if (!(high - low > 0.0)) {
    high = low + 1.0;
  }
  const double scale = 1.0 / (high - low);
  q.scaled.resize(d, total);
  int column = 0;
  for (auto& m : members) {
    Query::Sub sub;
    sub.weight = static_cast<double>(m.size()) / total;
    sub.mean = MeanOfFrames(flat, d, m);
    sub.z = StandardizeForCorrelation(sub.mean);
    sub.offset = column;
    for (int f : m) {
      const std::vector<float>& x = place.descriptors[f];
      for (int i = 0; i < d; ++i) q.scaled(i, column) = (x[i] - low) * scale;
      ++column;
    }
    sub.members = std::move(m);
    q.subs.push_back(std::move(sub));
  }
  return q;
}

// ---- Scoring -----------------------------------------------------------------

Eigen::MatrixXd PlaceMemory::GatherScaled(const std::vector<FrameRef>& refs) const {
  const int d = options_.descriptor_length;
  const double scale = 1.0 / (scale_high_ - scale_low_);
  Eigen::MatrixXd out(d, static_cast<Eigen::Index>(refs.size()));
  for (size_t c = 0; c < refs.size(); ++c) {
    const std::span<const float> x = Frame(refs[c]);
    for (int i = 0; i < d; ++i) out(i, static_cast<Eigen::Index>(c)) = (x[i] - scale_low_) * scale;
  }
  return out;
}

// η for every query subplace: fraction of its frames with f(x) > 0.
static std::vector<double> AcceptedFractions(const Eigen::VectorXd& values,
                                             const std::vector<int>& offsets,
                                             const std::vector<int>& sizes) {
  std::vector<double> eta(offsets.size(), 0.0);
  for (size_t j = 0; j < offsets.size(); ++j) {
    int accepted = 0;
    for (int c = 0; c < sizes[j]; ++c) accepted += values[offsets[j] + c] > 0.0 ? 1 : 0;
    eta[j] = static_cast<double>(accepted) / sizes[j];
  }
  return eta;
}

double PlaceMemory::AcceptedFraction(const FrameSvm& model, const Query& query,
                                     int query_subplace) const {
  if (model.support.empty()) return 0.0;
  const Query::Sub& sub = query.subs[query_subplace];
  OneClassSvmModel m;
  m.coefficients = model.coefficients;
  m.rho = model.rho;
  const Eigen::VectorXd values = OneClassDecisionValues(
      m, options_.svm.gamma, GatherScaled(model.support),
      query.scaled.middleCols(sub.offset, static_cast<Eigen::Index>(sub.members.size())));
  return AcceptedFractions(values, {0}, {static_cast<int>(sub.members.size())})[0];
}

double PlaceMemory::ViewCorrelation(const Query& query, int query_subplace,
                                    std::span<const float> mean, std::span<const double> z) const {
  if (options_.max_column_shift > 0) {
    return ShiftedCorrelation(query.subs[query_subplace].mean, mean, options_.view_column_length,
                              options_.max_column_shift);
  }
  return CorrelationOfStandardized(query.subs[query_subplace].z, z);
}

double PlaceMemory::SubplaceScore(const Query& query, int query_subplace,
                                  std::span<const float> mean, const std::vector<double>& z,
                                  const FrameSvm& model) const {
  return ViewCorrelation(query, query_subplace, mean, z) +
         AcceptedFraction(model, query, query_subplace);
}

double PlaceMemory::NodeScore(const Query& query, TreeNode node) const {
  const std::span<const float> mean = NodeMean(node);
  const std::vector<double> z =
      options_.max_column_shift > 0 ? std::vector<double>() : StandardizeForCorrelation(mean);
  const FrameSvm& model = node.is_leaf ? places_[node.index].model : nodes_[node.index].model;
  std::vector<double> eta(query.subs.size(), 0.0);
  if (!model.support.empty()) {
    OneClassSvmModel m;
    m.coefficients = model.coefficients;
    m.rho = model.rho;
    // One evaluation over every query frame at once.
    const Eigen::VectorXd values =
        OneClassDecisionValues(m, options_.svm.gamma, GatherScaled(model.support), query.scaled);
    std::vector<int> offsets, sizes;
    for (const Query::Sub& s : query.subs) {
      offsets.push_back(s.offset);
      sizes.push_back(static_cast<int>(s.members.size()));
    }
    eta = AcceptedFractions(values, offsets, sizes);
  }
  double g = 0.0;
  for (size_t j = 0; j < query.subs.size(); ++j) {
    g += query.subs[j].weight * (ViewCorrelation(query, static_cast<int>(j), mean, z) + eta[j]);
  }
  return g;
}

void PlaceMemory::FinishAtLeaf(const Query& query, int leaf, Recognition* out) const {
  const LearnedPlace& p = places_[leaf];
  int best = 0;
  double best_score = -1e300;
  for (size_t l = 0; l < p.subplaces.size(); ++l) {
    const std::vector<double> z = StandardizeForCorrelation(p.subplaces[l].mean);
    double f = 0.0;
    for (size_t j = 0; j < query.subs.size(); ++j) {
      f += query.subs[j].weight * SubplaceScore(query, static_cast<int>(j), p.subplaces[l].mean, z,
                                                p.subplaces[l].model);
    }
    if (f > best_score) {
      best_score = f;
      best = static_cast<int>(l);
    }
  }
  out->recognized = true;
  out->place_id = p.id;
  out->subplace = best;
  out->score = best_score;
}

Recognition PlaceMemory::WalkFromRoot(const Query& query) const {
  Recognition out;
  TreeNode current = tree_.root();
  if (current.is_leaf) {
    const double g = NodeScore(query, current);
    out.path.push_back({current, g});
    out.score = g;
    if (g <= options_.recognition_threshold) return out;
  }
  while (!current.is_leaf) {
    const auto [left, right] = tree_.Children(current.index);
    const double g_left = NodeScore(query, left);
    const double g_right = NodeScore(query, right);
    const bool take_left = g_left >= g_right;
    const TreeNode chosen = take_left ? left : right;
    const double g = take_left ? g_left : g_right;
    out.path.push_back({chosen, g});
    out.score = g;
    if (g <= options_.recognition_threshold) return out;
    current = chosen;
  }
  FinishAtLeaf(query, current.index, &out);
  return out;
}

std::vector<int> PlaceMemory::CandidateLeaves(const Query& query) const {
  std::vector<std::vector<double>> zs;
  std::vector<double> weights;
  for (const Query::Sub& s : query.subs) {
    zs.push_back(s.z);
    weights.push_back(s.weight);
  }
  return index_.Nearest(zs, weights, options_.candidate_count);
}

Recognition PlaceMemory::SearchCandidates(const Query& query) const {
  Recognition out;
  out.used_candidate_search = true;
  std::vector<int> candidates = CandidateLeaves(query);
  // Exact re-ranking by Σ_j w_j ρ.
  std::vector<std::pair<double, int>> ranked;
  for (int leaf : candidates) {
    const std::vector<double> z = StandardizeForCorrelation(places_[leaf].mean);
    double r = 0.0;
    for (size_t j = 0; j < query.subs.size(); ++j) {
      r += query.subs[j].weight * ViewCorrelation(query, static_cast<int>(j), places_[leaf].mean, z);
    }
    ranked.push_back({r, leaf});
  }
  std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  });
  if (static_cast<int>(ranked.size()) > options_.verified_candidates) {
    ranked.resize(options_.verified_candidates);
  }
  int winner = -1;
  double winner_score = -1e300;
  std::vector<RecognitionStep> winner_steps;
  double best_failed = -1e300;
  std::vector<RecognitionStep> best_failed_steps;
  for (const auto& [unused, leaf] : ranked) {
    std::vector<RecognitionStep> steps;
    TreeNode node = TreeNode::Leaf(leaf);
    double g = NodeScore(query, node);
    const double leaf_score = g;
    bool confirmed = true;
    for (int level = 0;; ++level) {
      steps.push_back({node, g});
      if (g <= options_.recognition_threshold) {
        confirmed = false;
        break;
      }
      if (level == options_.confirm_levels) break;
      const std::optional<int> parent = tree_.Parent(node);
      if (!parent.has_value()) break;
      const auto [left, right] = tree_.Children(*parent);
      const bool is_left = left == node;
      const double g_sibling = NodeScore(query, is_left ? right : left);
      // The walk takes the left child on ties.
      if (is_left ? g < g_sibling : g <= g_sibling) {
        confirmed = false;
        break;
      }
      node = TreeNode::Internal(*parent);
      g = NodeScore(query, node);
    }
    std::reverse(steps.begin(), steps.end());
    if (confirmed && leaf_score > winner_score) {
      winner = leaf;
      winner_score = leaf_score;
      winner_steps = std::move(steps);
    } else if (!confirmed && leaf_score > best_failed) {
      best_failed = leaf_score;
      best_failed_steps = std::move(steps);
    }
  }
  if (winner < 0) {
    out.path = std::move(best_failed_steps);
    out.score = ranked.empty() ? 0.0 : best_failed;
    return out;
  }
  out.path = std::move(winner_steps);
  FinishAtLeaf(query, winner, &out);
  return out;
}

Recognition PlaceMemory::RecognizeQuery(const Query& query, const ObserveContext& context) const {
  if (size() == 0 || size() < options_.min_places_for_recognition) return Recognition{};
  if (options_.rule == RecognitionRule::kBestPlace) return BestPlace(query, context);
  if (size() <= options_.exact_walk_max_places) return WalkFromRoot(query);
  return SearchCandidates(query);
}

absl::Status PlaceMemory::CheckContext(const ObserveContext& context) const {
  if (context.previous_place_id != 0 && place(context.previous_place_id) == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(
        "previous_place_id ", context.previous_place_id, " is not a learned place"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Recognition> PlaceMemory::Recognize(const DetectedPlace& place,
                                                   const ObserveContext& context) const {
  TOPOS_RETURN_IF_ERROR(CheckContext(context));
  TOPOS_ASSIGN_OR_RETURN(Query query, PrepareQuery(place));
  return RecognizeQuery(query, context);
}

// ---- Learning ------------------------------------------------------------------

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

bool PlaceMemory::RefreshInternal(int key, bool force) {
  const auto [left, right] = tree_.Children(key);
  return RefreshInternal(key, left, right, force);
}

bool PlaceMemory::RefreshInternal(int key, TreeNode left, TreeNode right, bool force) {
  std::vector<FrameRef>& sample = scratch_.sample;
  DeriveInternal(key, left, right, &sample);
  InternalNode& node = nodes_[key];
  if (!force && sample == node.sample) return false;
  node.sample = sample;
  node.model = Train(node.sample);
  return true;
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
  for (size_t j = 0; j < path.size(); ++j) {
    if (j + kStructsAhead < path.size()) {
      PrefetchStructs(path[j + kStructsAhead], lefts[j + kStructsAhead]);
    }
    if (j + kDataAhead < path.size()) PrefetchData(path[j + kDataAhead], lefts[j + kDataAhead]);
    const TreeNode right = j == 0 ? TreeNode::Leaf(leaf) : TreeNode::Internal(path[j - 1]);
    RefreshInternal(path[j], lefts[j], right, /*force=*/false);
  }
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
  for (int key : tree_.PathToRoot(leaf)) {
    if (RefreshInternal(key, /*force=*/false)) decision.changed_nodes.push_back(key);
  }
  index_.Update(leaf, places_[leaf].mean);
  return decision;
}

absl::StatusOr<Decision> PlaceMemory::Learn(const DetectedPlace& place, std::string_view robot_id,
                                            const ObserveContext& context) {
  TOPOS_RETURN_IF_ERROR(CheckContext(context));
  TOPOS_ASSIGN_OR_RETURN(Query query, PrepareQuery(place));
  Decision decision = LearnQuery(query, robot_id);
  Link(context.previous_place_id, decision.place_id, &decision.changed_places);
  return decision;
}

absl::StatusOr<Decision> PlaceMemory::Merge(uint64_t place_id, const DetectedPlace& place,
                                            std::string_view robot_id) {
  if (this->place(place_id) == nullptr) {
    return absl::NotFoundError(absl::StrCat("place_id ", place_id, " is not a learned place"));
  }
  TOPOS_ASSIGN_OR_RETURN(Query query, PrepareQuery(place));
  return MergeQuery(static_cast<int>(place_id - 1), query, robot_id);
}

absl::StatusOr<Decision> PlaceMemory::Observe(const DetectedPlace& place, std::string_view robot_id,
                                              const ObserveContext& context) {
  TOPOS_RETURN_IF_ERROR(CheckContext(context));
  TOPOS_ASSIGN_OR_RETURN(Query query, PrepareQuery(place));
  Recognition recognition = RecognizeQuery(query, context);
  Decision decision = recognition.recognized
                          ? MergeQuery(static_cast<int>(recognition.place_id - 1), query, robot_id)
                          : LearnQuery(query, robot_id);
  if (recognition.recognized) decision.subplace = recognition.subplace;
  decision.score = recognition.score;
  decision.recognition = std::move(recognition);
  Link(context.previous_place_id, decision.place_id, &decision.changed_places);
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
  for (int key : tree_.BottomUpOrder()) RefreshInternal(key, /*force=*/false);
  return absl::OkStatus();
}

size_t PlaceMemory::MemoryBytes() const {
  auto svm_bytes = [](const FrameSvm& m) {
    return m.support.capacity() * sizeof(FrameRef) + m.coefficients.capacity() * sizeof(double);
  };
  size_t bytes = sizeof(*this) + index_.MemoryBytes();
  for (const LearnedPlace& p : places_) {
    bytes += sizeof(p) + p.frame_ids.capacity() * sizeof(uint64_t) +
             p.descriptors.capacity() * sizeof(float) + p.mean.capacity() * sizeof(float) +
             svm_bytes(p.model);
    for (const LearnedSubplace& s : p.subplaces) {
      bytes += sizeof(s) + s.frames.capacity() * sizeof(int) + s.mean.capacity() * sizeof(float) +
               svm_bytes(s.model);
    }
    for (const std::string& s : p.robot_ids) bytes += sizeof(s) + s.capacity();
    bytes += p.neighbours.capacity() * sizeof(uint64_t);
  }
  for (const auto& s : leaf_samples_) bytes += sizeof(s) + s.capacity() * sizeof(FrameRef);
  for (const InternalNode& n : nodes_) {
    bytes += sizeof(n) + n.mean.capacity() * sizeof(float) +
             n.sample.capacity() * sizeof(FrameRef) + svm_bytes(n.model);
  }
  // Tree: anchors and their sketches, SLINK arrays and leader lists.
  bytes += tree_.MemoryBytes();
  return bytes;
}

}  // namespace topos
