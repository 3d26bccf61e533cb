// PlaceMemory: its options, the validation and preprocessing of a query,
// and the public operations (recognition: place_memory_recognition.cc and
// place_memory_best_place.cc; learning: place_memory_learning.cc; records:
// place_memory_state.cc).
// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/place_memory.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/place_memory_query.h"

namespace topos {

namespace {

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
  if (node_retrain_budget < -1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "node_retrain_budget must be >= 0, or -1 for unlimited; got ", node_retrain_budget));
  }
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
  if (std::isnan(path_threshold) || path_threshold == -std::numeric_limits<double>::infinity()) {
    return absl::InvalidArgumentError("path_threshold must be finite or +inf (off)");
  }
  if (!(path_vote_fraction >= 0.0 && path_vote_fraction <= 1.0)) {
    return absl::InvalidArgumentError("path_vote_fraction must be in [0, 1]");
  }
  if (std::isnan(band_threshold) || band_threshold == -std::numeric_limits<double>::infinity()) {
    return absl::InvalidArgumentError("band_threshold must be finite or +inf (off)");
  }
  if (!(std::isfinite(band_margin) && band_margin >= 0.0)) {
    return absl::InvalidArgumentError("band_margin must be finite and >= 0");
  }
  if (!(band_fraction > 0.0 && band_fraction <= 1.0)) {
    return absl::InvalidArgumentError("band_fraction must be in (0, 1]");
  }
  if (!(min_own_place_svm_votes >= 0.0 && min_own_place_svm_votes <= 1.0)) {
    return absl::InvalidArgumentError("min_own_place_svm_votes must be in [0, 1]");
  }
  if (path_length < 1) {
    return absl::InvalidArgumentError(absl::StrCat("path_length must be >= 1, got ", path_length));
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


absl::Status PlaceMemory::CheckContext(const ObserveContext& context) const {
  if (context.previous_place_id != 0 && place(context.previous_place_id) == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(
        "previous_place_id ", context.previous_place_id, " is not a learned place"));
  }
  if (context.path_place_id != 0 && place(context.path_place_id) == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat("path_place_id ", context.path_place_id, " is not a learned place"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Recognition> PlaceMemory::Recognize(const DetectedPlace& place,
                                                   const ObserveContext& context) const {
  TOPOS_RETURN_IF_ERROR(CheckContext(context));
  TOPOS_ASSIGN_OR_RETURN(Query query, PrepareQuery(place));
  return RecognizeQuery(query, context);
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
  query.robot_id = robot_id;
  Recognition recognition = RecognizeQuery(query, context);
  Decision decision = recognition.recognized
                          ? MergeQuery(static_cast<int>(recognition.place_id - 1), query, robot_id)
                          : LearnQuery(query, robot_id);
  if (recognition.recognized) decision.subplace = recognition.subplace;
  decision.score = recognition.score;
  if (options_.path_rule() &&
      (recognition.recognized ||
       (recognition.best_place_id != 0 && recognition.best_score > options_.path_threshold))) {
    decision.path_place_id =
        recognition.recognized ? recognition.place_id : recognition.best_place_id;
    decision.path_from_id = recognition.on_path ? context.path_place_id : 0;
    decision.path_length = recognition.on_path ? std::max(context.path_length, 1) + 1 : 1;
    if (recognition.recognized && !recognition.path_relaxed) {
      decision.path_length = std::max(decision.path_length, options_.path_length);
    }
  }
  decision.recognition = std::move(recognition);
  Link(context.previous_place_id, decision.place_id, &decision.changed_places);
  return decision;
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
  // std::set: a node of three pointers, a colour and the key.
  bytes += pending_.size() * (4 * sizeof(void*) + sizeof(int));
  // Tree: anchors and their sketches, SLINK arrays and leader lists.
  bytes += tree_.MemoryBytes();
  return bytes;
}

}  // namespace topos
