// PlaceMemory's serialised form (proto/topos/v1/memory_state.proto): records
// out, validated records in. Derived state (means, training samples, the
// candidate index, leader lists) is never stored; it is rebuilt on restore.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/place_memory.h"

namespace topos {
namespace {

constexpr uint32_t kFormatVersion = 1;

void SvmToProto(const FrameSvm& model, topos::v1::OneClassSvmState* out) {
  out->set_rho(model.rho);
  for (const FrameRef& r : model.support) {
    topos::v1::FrameRef* ref = out->add_support_vectors();
    ref->set_leaf(r.leaf);
    ref->set_frame(r.frame);
  }
  out->mutable_coefficients()->Add(model.coefficients.begin(), model.coefficients.end());
}

// frame_counts[leaf] bounds the references.
absl::StatusOr<FrameSvm> SvmFromProto(const topos::v1::OneClassSvmState& in,
                                      const std::vector<int>& frame_counts,
                                      const std::string& field) {
  if (in.support_vectors_size() != in.coefficients_size()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": ", in.support_vectors_size(),
                                                   " support vectors for ", in.coefficients_size(),
                                                   " coefficients"));
  }
  if (!std::isfinite(in.rho())) return absl::InvalidArgumentError(field + ".rho is not finite");
  FrameSvm out;
  out.rho = in.rho();
  for (int i = 0; i < in.support_vectors_size(); ++i) {
    const topos::v1::FrameRef& r = in.support_vectors(i);
    if (r.leaf() >= frame_counts.size() || static_cast<int>(r.frame()) >= frame_counts[r.leaf()]) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".support_vectors[", i, "] refers to a missing frame"));
    }
    if (!std::isfinite(in.coefficients(i))) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".coefficients[", i, "] is not finite"));
    }
    out.support.push_back({r.leaf(), r.frame()});
    out.coefficients.push_back(in.coefficients(i));
  }
  return out;
}

void OptionsToProto(const PlaceMemoryOptions& o, topos::v1::PlaceMemoryOptionsState* out) {
  out->set_recognition_threshold(o.recognition_threshold);
  out->set_svm_nu(o.svm.nu);
  out->set_svm_gamma(o.svm.gamma);
  out->set_svm_tolerance(o.svm.tolerance);
  out->set_min_places_for_recognition(o.min_places_for_recognition);
  out->set_max_training_vectors(o.max_training_vectors);
  out->set_exact_walk_max_places(o.exact_walk_max_places);
  out->set_candidate_count(o.candidate_count);
  out->set_verified_candidates(o.verified_candidates);
  out->set_confirm_levels(o.confirm_levels);
  out->set_projection_dimension(o.projection_dimension);
  out->set_descriptor_length(o.descriptor_length);
  out->set_recognition_rule(static_cast<uint32_t>(o.rule));
  out->set_recognition_margin(o.recognition_margin);
  out->set_sequence_margin(o.sequence_margin);
  out->set_view_column_length(o.view_column_length);
  out->set_max_column_shift(o.max_column_shift);
  out->set_sequence_hops(o.sequence_hops);
  // Absent = off (+inf), so memories without the rule keep their bytes.
  if (std::isfinite(o.path_threshold)) out->set_path_threshold(o.path_threshold);
  if (o.path_length != 1) out->set_path_length(o.path_length);
  out->set_path_vote_fraction(o.path_vote_fraction);
  // Absent = off, as for the path rule.
  if (std::isfinite(o.band_threshold)) {
    out->set_band_threshold(o.band_threshold);
    out->set_band_margin(o.band_margin);
    out->set_band_fraction(o.band_fraction);
  }
  // 0 (off) is absent on the wire, so memories without the floor keep their
  // bytes; a restored memory keeps the floor its map was made with.
  out->set_min_own_place_svm_votes(o.min_own_place_svm_votes);
  // Absent = unlimited, as for the rules above.
  if (o.node_retrain_budget >= 0) out->set_node_retrain_budget(o.node_retrain_budget);
}

PlaceMemoryOptions OptionsFromProto(const topos::v1::PlaceMemoryOptionsState& in) {
  // uint32 fields are clamped into int range so Validate() sees the problem.
  auto to_int = [](uint32_t v) { return v > 1u << 30 ? -1 : static_cast<int>(v); };
  PlaceMemoryOptions o;
  o.recognition_threshold = in.recognition_threshold();
  o.svm.nu = in.svm_nu();
  o.svm.gamma = in.svm_gamma();
  o.svm.tolerance = in.svm_tolerance();
  o.min_places_for_recognition = to_int(in.min_places_for_recognition());
  o.max_training_vectors = to_int(in.max_training_vectors());
  o.exact_walk_max_places = to_int(in.exact_walk_max_places());
  o.candidate_count = to_int(in.candidate_count());
  o.verified_candidates = to_int(in.verified_candidates());
  o.confirm_levels = to_int(in.confirm_levels());
  o.projection_dimension = to_int(in.projection_dimension());
  o.descriptor_length = to_int(in.descriptor_length());
  // Absent in memories saved before these fields: 0 = the thesis's walk with
  // the rigid ρ, what those memories ran.
  o.rule = static_cast<RecognitionRule>(to_int(in.recognition_rule()));
  o.recognition_margin = in.recognition_margin();
  o.sequence_margin = in.sequence_margin();
  o.view_column_length = to_int(in.view_column_length());
  o.max_column_shift = to_int(in.max_column_shift());
  o.sequence_hops = in.sequence_hops() == 0 ? 1 : to_int(in.sequence_hops());
  if (in.has_path_threshold()) o.path_threshold = in.path_threshold();
  o.path_length = in.path_length() == 0 ? 1 : to_int(in.path_length());
  o.path_vote_fraction = in.path_vote_fraction();
  if (in.has_band_threshold()) {
    o.band_threshold = in.band_threshold();
    o.band_margin = in.band_margin();
    o.band_fraction = in.band_fraction();
  }
  o.min_own_place_svm_votes = in.min_own_place_svm_votes();
  // Out of int range: -2, which Validate() names.
  if (in.has_node_retrain_budget()) {
    o.node_retrain_budget =
        in.node_retrain_budget() > static_cast<uint32_t>(std::numeric_limits<int>::max())
            ? -2
            : static_cast<int>(in.node_retrain_budget());
  }
  return o;
}

// Finite is not enough: a stored 1e20 makes a squared distance infinite and
// the next learn abort in the SLINK insert (RELIABILITY.md §12.1).
absl::Status CheckDescriptorValues(const google::protobuf::RepeatedField<float>& values,
                                   int length, const std::string& field) {
  if (values.size() != length) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " has ", values.size(), " values, want ", length));
  }
  for (int i = 0; i < values.size(); ++i) {
    if (!(std::fabs(values[i]) <= kMaxDescriptorValue)) {
      return absl::InvalidArgumentError(absl::StrCat(
          field, "[", i, "] = ", values[i], " is not finite or beyond +-", kMaxDescriptorValue));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<topos::v1::LearnedPlaceRecord> PlaceMemory::PlaceRecord(uint64_t place_id) const {
  const LearnedPlace* p = place(place_id);
  if (p == nullptr) return absl::NotFoundError(absl::StrCat("place_id ", place_id, " is unknown"));
  topos::v1::LearnedPlaceRecord out;
  out.set_place_id(p->id);
  out.set_leaf_index(p->leaf);
  const std::span<const float> anchor = tree_.anchor(p->leaf);
  out.mutable_anchor_mean()->Add(anchor.begin(), anchor.end());
  const size_t d = options_.descriptor_length;
  for (int f = 0; f < p->frame_count(); ++f) {
    topos::v1::LearnedFrame* frame = out.add_frames();
    frame->set_frame_id(p->frame_ids[f]);
    frame->mutable_values()->Add(p->descriptors.begin() + f * d,
                                 p->descriptors.begin() + (f + 1) * d);
  }
  for (const LearnedSubplace& s : p->subplaces) {
    topos::v1::LearnedSubplace* sub = out.add_subplaces();
    for (int f : s.frames) sub->add_frames(f);
    SvmToProto(s.model, sub->mutable_model());
  }
  SvmToProto(p->model, out.mutable_model());
  for (const std::string& s : p->robot_ids) out.add_robot_ids(s);
  for (uint64_t id : p->neighbours) out.add_neighbour_place_ids(id);
  return out;
}

absl::StatusOr<topos::v1::TreeNodeRecord> PlaceMemory::NodeRecord(int key) const {
  if (key < 0 || key >= tree_.internal_count()) {
    return absl::NotFoundError(absl::StrCat("node key ", key, " is unknown"));
  }
  topos::v1::TreeNodeRecord out;
  out.set_key(key);
  out.set_pointer(tree_.pointer(key));
  out.set_height(tree_.height(key));
  SvmToProto(nodes_[key].model, out.mutable_model());
  if (nodes_[key].stale) out.set_model_stale(true);
  return out;
}

topos::v1::MemoryState PlaceMemory::ToProto() const {
  topos::v1::MemoryState out;
  out.set_format_version(kFormatVersion);
  OptionsToProto(options_, out.mutable_options());
  out.set_scale_frozen(scale_frozen_);
  out.set_scale_low(scale_low_);
  out.set_scale_high(scale_high_);
  out.set_next_place_id(places_.size() + 1);
  for (const LearnedPlace& p : places_) *out.add_places() = *PlaceRecord(p.id);
  for (int k = 0; k < tree_.internal_count(); ++k) *out.add_nodes() = *NodeRecord(k);
  return out;
}

absl::StatusOr<PlaceMemory> PlaceMemory::FromProto(const topos::v1::MemoryState& state) {
  // The counts first, as always: Begin only knows next_place_id.
  if (state.format_version() == kFormatVersion &&
      OptionsFromProto(state.options()).Validate().ok()) {
    const int n = state.places_size();
    if (state.next_place_id() != static_cast<uint64_t>(n) + 1) {
      return absl::InvalidArgumentError(absl::StrCat("next_place_id ", state.next_place_id(),
                                                     " does not follow ", n, " places"));
    }
    if (state.nodes_size() != (n > 0 ? n - 1 : 0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("nodes: ", state.nodes_size(), " records for ", n, " places"));
    }
  }
  TOPOS_ASSIGN_OR_RETURN(Restorer restorer, Restorer::Begin(state));
  for (const topos::v1::LearnedPlaceRecord& r : state.places()) {
    TOPOS_RETURN_IF_ERROR(restorer.AddPlace(r));
  }
  for (const topos::v1::TreeNodeRecord& r : state.nodes()) {
    TOPOS_RETURN_IF_ERROR(restorer.AddNode(r));
  }
  return std::move(restorer).Finish();
}

absl::StatusOr<PlaceMemory::Restorer> PlaceMemory::Restorer::Begin(
    const topos::v1::MemoryState& header) {
  if (header.format_version() != kFormatVersion) {
    return absl::InvalidArgumentError(
        absl::StrCat("format_version ", header.format_version(), " is not ", kFormatVersion));
  }
  const PlaceMemoryOptions options = OptionsFromProto(header.options());
  if (absl::Status s = options.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("options.", s.message()));
  }
  if (header.next_place_id() == 0 ||
      header.next_place_id() > static_cast<uint64_t>(std::numeric_limits<int>::max())) {
    return absl::InvalidArgumentError(
        absl::StrCat("next_place_id ", header.next_place_id(), " is out of range"));
  }
  Restorer r{PlaceMemory(options)};
  r.next_place_id_ = header.next_place_id();
  const size_t n = r.next_place_id_ - 1;
  if (n > 0) {
    if (!header.scale_frozen() || !std::isfinite(header.scale_low()) ||
        !std::isfinite(header.scale_high()) || !(header.scale_high() > header.scale_low())) {
      return absl::InvalidArgumentError(
          "scale_low/scale_high: not a frozen, finite, increasing pair");
    }
    r.memory_.scale_frozen_ = true;
    r.memory_.scale_low_ = header.scale_low();
    r.memory_.scale_high_ = header.scale_high();
  }
  // next_place_id is only a claim until the records arrive (a corrupt
  // header or an imported archive could name 2^31 places), so the reserve
  // is capped; bigger maps grow the vectors.
  constexpr size_t kMaxReservedPlaces = size_t{1} << 18;
  const size_t reserved = std::min(n, kMaxReservedPlaces);
  r.memory_.places_.reserve(reserved);
  r.place_models_.reserve(reserved);
  r.frame_counts_.reserve(reserved);
  r.anchors_.reserve(reserved * options.descriptor_length);
  r.nodes_.reserve(reserved);
  return r;
}

absl::Status PlaceMemory::Restorer::AddPlace(const topos::v1::LearnedPlaceRecord& r) {
  const int i = static_cast<int>(memory_.places_.size());
  const int n = static_cast<int>(next_place_id_ - 1);
  const int d = memory_.options_.descriptor_length;
  if (i >= n) {
    return absl::InvalidArgumentError(
        absl::StrCat("next_place_id ", next_place_id_, " does not follow ", i + 1, " places"));
  }
  if (!nodes_.empty()) return absl::InvalidArgumentError("places after tree nodes");
  const std::string field = absl::StrCat("places[", i, "]");
  if (r.leaf_index() != static_cast<uint32_t>(i) || r.place_id() != static_cast<uint64_t>(i) + 1) {
    return absl::InvalidArgumentError(field + ": leaf_index/place_id out of sequence");
  }
  TOPOS_RETURN_IF_ERROR(CheckDescriptorValues(r.anchor_mean(), d, field + ".anchor_mean"));
  if (r.frames_size() == 0) return absl::InvalidArgumentError(field + ".frames is empty");
  LearnedPlace p;
  p.id = r.place_id();
  p.leaf = i;
  p.descriptors.resize(static_cast<size_t>(r.frames_size()) * d);
  for (int f = 0; f < r.frames_size(); ++f) {
    TOPOS_RETURN_IF_ERROR(CheckDescriptorValues(
        r.frames(f).values(), d, absl::StrCat(field, ".frames[", f, "].descriptor")));
    p.frame_ids.push_back(r.frames(f).frame_id());
    std::copy_n(r.frames(f).values().data(), d, p.descriptors.data() + static_cast<size_t>(f) * d);
  }
  if (r.subplaces_size() == 0) return absl::InvalidArgumentError(field + ".subplaces is empty");
  PendingModels models;
  models.place = r.model();
  for (int s = 0; s < r.subplaces_size(); ++s) {
    const topos::v1::LearnedSubplace& sub = r.subplaces(s);
    const std::string sub_field = absl::StrCat(field, ".subplaces[", s, "].frames");
    if (sub.frames_size() == 0) return absl::InvalidArgumentError(sub_field + " is empty");
    LearnedSubplace learned;
    for (int k = 0; k < sub.frames_size(); ++k) {
      const uint32_t f = sub.frames(k);
      if (f >= static_cast<uint32_t>(r.frames_size()) || (k > 0 && f <= sub.frames(k - 1))) {
        return absl::InvalidArgumentError(
            absl::StrCat(sub_field, "[", k, "] is out of range or not ascending"));
      }
      learned.frames.push_back(static_cast<int>(f));
    }
    p.subplaces.push_back(std::move(learned));
    models.subplaces.push_back(sub.model());
  }
  for (const std::string& s : r.robot_ids()) p.robot_ids.push_back(s);
  for (int k = 0; k < r.neighbour_place_ids_size(); ++k) {
    const uint64_t id = r.neighbour_place_ids(k);
    if (id == 0 || id > static_cast<uint64_t>(n) || id == p.id ||
        (k > 0 && id <= r.neighbour_place_ids(k - 1))) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".neighbour_place_ids[", k, "] = ", id,
                       " is not another place's id in ascending order"));
    }
    p.neighbours.push_back(id);
  }
  anchors_.insert(anchors_.end(), r.anchor_mean().begin(), r.anchor_mean().end());
  frame_counts_.push_back(r.frames_size());
  place_models_.push_back(std::move(models));
  memory_.places_.push_back(std::move(p));
  return absl::OkStatus();
}

absl::Status PlaceMemory::Restorer::AddNode(const topos::v1::TreeNodeRecord& r) {
  const int n = static_cast<int>(next_place_id_ - 1);
  if (static_cast<int>(nodes_.size()) + 1 >= n) {
    return absl::InvalidArgumentError(
        absl::StrCat("nodes: more than ", nodes_.size(), " records for ", n, " places"));
  }
  nodes_.push_back(r);
  return absl::OkStatus();
}

absl::StatusOr<PlaceMemory> PlaceMemory::Restorer::Finish() && {
  const int n = static_cast<int>(memory_.places_.size());
  const int d = memory_.options_.descriptor_length;
  if (next_place_id_ != static_cast<uint64_t>(n) + 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("next_place_id ", next_place_id_, " does not follow ", n, " places"));
  }
  if (static_cast<int>(nodes_.size()) != (n > 0 ? n - 1 : 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("nodes: ", nodes_.size(), " records for ", n, " places"));
  }
  PlaceMemory& memory = memory_;
  for (int i = 0; i < n; ++i) {
    const std::string field = absl::StrCat("places[", i, "]");
    LearnedPlace& p = memory.places_[i];
    const PendingModels& models = place_models_[i];
    TOPOS_ASSIGN_OR_RETURN(p.model, SvmFromProto(models.place, frame_counts_, field + ".model"));
    for (size_t s = 0; s < models.subplaces.size(); ++s) {
      TOPOS_ASSIGN_OR_RETURN(p.subplaces[s].model,
                             SvmFromProto(models.subplaces[s], frame_counts_,
                                          absl::StrCat(field, ".subplaces[", s, "].model")));
    }
  }
  place_models_ = {};

  // Links are stored at both ends (one write batch holds both records).
  for (const LearnedPlace& p : memory.places_) {
    for (uint64_t id : p.neighbours) {
      const std::vector<uint64_t>& back = memory.places_[id - 1].neighbours;
      if (!std::binary_search(back.begin(), back.end(), p.id)) {
        return absl::InvalidArgumentError(absl::StrCat("places[", p.leaf, "] links place ", id,
                                                       ", which does not link it back"));
      }
    }
  }

  // The tree.
  std::vector<int> pointer(n);
  std::vector<double> height(n);
  for (int k = 0; k + 1 < n; ++k) {
    const topos::v1::TreeNodeRecord& r = nodes_[k];
    if (r.key() != static_cast<uint32_t>(k)) {
      return absl::InvalidArgumentError(absl::StrCat("nodes[", k, "].key is ", r.key()));
    }
    pointer[k] = r.pointer() > static_cast<uint32_t>(n) ? n : static_cast<int>(r.pointer());
    height[k] = r.height();
  }
  if (n > 0) {
    pointer[n - 1] = n - 1;
    height[n - 1] = std::numeric_limits<double>::infinity();
  }
  absl::StatusOr<PlaceTree> tree =
      PlaceTree::FromArrays(d, std::move(anchors_), std::move(pointer), std::move(height));
  if (!tree.ok())
    return absl::InvalidArgumentError(absl::StrCat("nodes: ", tree.status().message()));
  memory.tree_ = *std::move(tree);

  // Derived state, bottom-up; stored models are kept, never retrained.
  memory.leaf_samples_.resize(n);
  std::vector<int> all;
  for (int i = 0; i < n; ++i) {
    LearnedPlace& p = memory.places_[i];
    all.resize(p.frame_count());
    for (int f = 0; f < p.frame_count(); ++f) all[f] = f;
    p.mean = MeanOfFrames(p.descriptors, d, all);
    for (LearnedSubplace& s : p.subplaces) s.mean = MeanOfFrames(p.descriptors, d, s.frames);
    memory.leaf_samples_[i] = memory.LeafSample(i);
    memory.index_.Add(p.mean);
  }
  memory.nodes_.assign(memory.tree_.internal_count(), InternalNode{});
  for (int key : memory.tree_.BottomUpOrder()) {
    memory.nodes_[key].sample = memory.DeriveInternal(key);
    TOPOS_ASSIGN_OR_RETURN(memory.nodes_[key].model,
                           SvmFromProto(nodes_[key].model(), frame_counts_,
                                        absl::StrCat("nodes[", key, "].model")));
    if (nodes_[key].model_stale()) {
      memory.nodes_[key].stale = true;
      memory.pending_.insert(key);
    }
  }
  return std::move(memory_);
}

}  // namespace topos
