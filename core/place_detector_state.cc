// PlaceDetector <-> topos.v1.PlaceDetectorState (the methods ToProto and
// FromProto of core/place_detector.h).
//
// FromProto validates structure, not history: descriptors, id order, window
// positions and the SLINK arrays are checked, but the hierarchy is not
// recomputed from the descriptors (that would cost O(n^2) per restore). A
// state that passes is one the rules could be in; a wrong-but-valid
// hierarchy can only change how a place is split into subplaces.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/place_detector.h"
#include "topos/v1/detector_state.pb.h"

namespace topos {
namespace {

constexpr uint32_t kFormatVersion = 1;

void WriteFrame(uint64_t frame_id, const std::vector<float>& descriptor, v1::DetectorFrame* out) {
  out->set_frame_id(frame_id);
  out->mutable_values()->Assign(descriptor.begin(), descriptor.end());
}

absl::Status CheckDescriptor(const std::string& field, const v1::DetectorFrame& frame,
                             int expected_length) {
  if (frame.values_size() != expected_length) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".descriptor has ", frame.values_size(),
                                                   " values, expected ", expected_length));
  }
  for (int i = 0; i < frame.values_size(); ++i) {
    const float v = frame.values(i);
    if (!IsDescriptorValue(v)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".descriptor[", i, "] = ", v,
                                                     ", must be finite and in [0, ",
                                                     kMaxDescriptorValue, "]"));
    }
  }
  return absl::OkStatus();
}

// Checks the frames of `list` and that their ids continue the strictly
// increasing sequence whose last id is *last_id (nullopt: none yet).
absl::Status CheckFrameList(const char* name,
                            const google::protobuf::RepeatedPtrField<v1::DetectorFrame>& list,
                            int expected_length, std::optional<uint64_t>* last_id) {
  for (int i = 0; i < list.size(); ++i) {
    const std::string field = absl::StrCat(name, "[", i, "]");
    TOPOS_RETURN_IF_ERROR(CheckDescriptor(field, list[i], expected_length));
    if (last_id->has_value() && list[i].frame_id() <= **last_id) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".frame_id = ", list[i].frame_id(),
                                                     " is not above the preceding held frame id ",
                                                     **last_id));
    }
    *last_id = list[i].frame_id();
  }
  return absl::OkStatus();
}

// The fields of the other segmentation are empty; kViewChange's are within
// the bounds its rules keep; the stream mean matches the options.
absl::Status CheckViewChangeState(const PlaceDetectorOptions& options,
                                  const v1::PlaceDetectorState& state) {
  const uint64_t w = static_cast<uint64_t>(options.change_window);
  if (options.segmentation == Segmentation::kViewChange) {
    if (state.has_window() || state.reservoir_size() > 0) {
      return absl::InvalidArgumentError(
          "window/reservoir are set although the segmentation is kViewChange");
    }
    if (static_cast<uint64_t>(state.waiting_frames_size()) > 2 * w - 1) {
      return absl::InvalidArgumentError(absl::StrCat("waiting_frames holds ",
                                                     state.waiting_frames_size(),
                                                     " frames, at most 2 change_window - 1 = ",
                                                     2 * w - 1));
    }
    const uint64_t known = state.next_decision_position() + state.waiting_frames_size();
    if (static_cast<uint64_t>(state.changes_size()) > 2 * w + 1 ||
        (state.changes_size() > 0 &&
         (state.change_first_position() < w ||
          state.change_first_position() + state.changes_size() + w > known + 1))) {
      return absl::InvalidArgumentError(absl::StrCat(
          "changes: ", state.changes_size(), " scores from position ",
          state.change_first_position(), " do not fit ", known, " frames"));
    }
    for (int i = 0; i < state.changes_size(); ++i) {
      if (!std::isfinite(state.changes(i)) || state.changes(i) < 0 || state.changes(i) > 2) {
        return absl::InvalidArgumentError(
            absl::StrCat("changes[", i, "] = ", state.changes(i), ", must be in [0, 2]"));
      }
    }
  } else if (state.waiting_frames_size() > 0 || state.changes_size() > 0 ||
             state.next_decision_position() > 0) {
    return absl::InvalidArgumentError(
        "waiting_frames/changes are set although the segmentation is kCoherency");
  }
  if (state.uninformative_run() > state.frames_accepted()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "uninformative_run = ", state.uninformative_run(), " is above frames_accepted"));
  }
  const bool mean = options.stream_mean_prior_frames > 0 && state.view_count() > 0;
  if (mean ? state.view_sum_size() != options.place_view_size()
           : (state.view_sum_size() > 0 || state.view_count() > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "view_sum has ", state.view_sum_size(), " values for view_count ", state.view_count(),
        " and a place view of ", options.place_view_size(), " (stream_mean_prior_frames ",
        options.stream_mean_prior_frames, ")"));
  }
  for (int i = 0; i < state.view_sum_size(); ++i) {
    if (!std::isfinite(state.view_sum(i))) {
      return absl::InvalidArgumentError(absl::StrCat("view_sum[", i, "] is not finite"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

v1::PlaceDetectorState PlaceDetector::ToProto() const {
  v1::PlaceDetectorState state;
  state.set_format_version(kFormatVersion);
  state.set_frames_accepted(frames_accepted_);
  if (last_frame_id_.has_value()) state.set_last_frame_id(*last_frame_id_);
  for (size_t i = 0; i < place_.size(); ++i) {
    WriteFrame(place_[i], place_descriptors_[i], state.add_place_frames());
  }
  v1::SlinkArrays* arrays = state.mutable_place_hierarchy();
  arrays->mutable_pointer()->Assign(place_hierarchy_.pointer().begin(),
                                    place_hierarchy_.pointer().end());
  arrays->mutable_height()->Assign(place_hierarchy_.height().begin(),
                                   place_hierarchy_.height().end());
  if (window_.has_value()) {
    v1::TemporalWindowState* window = state.mutable_window();
    window->set_start_sequence(window_->start);
    window->set_end_sequence(window_->end);
    for (const HeldFrame& frame : window_->frames) {
      WriteFrame(frame.frame_id, frame.descriptor, window->add_frames());
    }
  }
  for (const HeldFrame& frame : reservoir_) {
    WriteFrame(frame.frame_id, frame.descriptor, state.add_reservoir());
  }
  if (previous_.has_value()) {
    WriteFrame(previous_->frame_id, previous_->descriptor, state.mutable_previous());
    state.set_previous_has_hue(previous_has_hue_);
  }
  state.set_places_emitted(places_emitted_);
  state.set_places_discarded(places_discarded_);
  state.set_valid_windows(valid_windows_);
  state.set_noisy_windows(noisy_windows_);
  for (const HeldFrame& frame : waiting_) {
    WriteFrame(frame.frame_id, frame.descriptor, state.add_waiting_frames());
  }
  state.set_next_decision_position(next_decision_);
  state.set_change_first_position(change_first_);
  state.mutable_changes()->Assign(changes_.begin(), changes_.end());
  state.set_uninformative_run(uninformative_run_);
  state.mutable_view_sum()->Assign(view_sum_.begin(), view_sum_.end());
  state.set_view_count(view_count_);
  return state;
}

absl::StatusOr<PlaceDetector> PlaceDetector::FromProto(const PlaceDetectorOptions& options,
                                                       const v1::PlaceDetectorState& state) {
  TOPOS_RETURN_IF_ERROR(options.Validate());
  if (state.format_version() != kFormatVersion) {
    return absl::InvalidArgumentError(
        absl::StrCat("format_version = ", state.format_version(), ", expected ", kFormatVersion));
  }
  // Held frames, in stream order: place, window, reservoir; then previous.
  // Held frames carry the place view, `previous` the whole descriptor.
  const int held_length = options.place_view_size();
  std::optional<uint64_t> last_held_id;
  TOPOS_RETURN_IF_ERROR(CheckFrameList("place_frames", state.place_frames(), held_length, &last_held_id));
  if (state.has_window()) {
    TOPOS_RETURN_IF_ERROR(CheckFrameList("window.frames", state.window().frames(), held_length,
                                         &last_held_id));
  }
  TOPOS_RETURN_IF_ERROR(CheckFrameList("reservoir", state.reservoir(), held_length, &last_held_id));
  TOPOS_RETURN_IF_ERROR(
      CheckFrameList("waiting_frames", state.waiting_frames(), held_length, &last_held_id));
  TOPOS_RETURN_IF_ERROR(CheckViewChangeState(options, state));

  const uint64_t held = static_cast<uint64_t>(state.place_frames_size()) +
                        (state.has_window() ? state.window().frames_size() : 0) +
                        state.reservoir_size() + state.waiting_frames_size();
  if (held > state.frames_accepted()) {
    return absl::InvalidArgumentError(absl::StrCat("frames_accepted = ", state.frames_accepted(),
                                                   " is below the ", held, " frames held"));
  }
  if (state.frames_accepted() > 0 && !state.has_last_frame_id()) {
    return absl::InvalidArgumentError("last_frame_id is absent although frames were accepted");
  }
  if (state.frames_accepted() == 0 && state.has_last_frame_id()) {
    return absl::InvalidArgumentError("last_frame_id is set although no frame was accepted");
  }
  if (state.reservoir_size() > 0 && !state.has_window()) {
    return absl::InvalidArgumentError("reservoir holds frames but no window is open");
  }
  if (state.has_previous()) {
    TOPOS_RETURN_IF_ERROR(CheckDescriptor("previous", state.previous(), options.descriptor_length));
    if (last_held_id.has_value() && state.previous().frame_id() < *last_held_id) {
      return absl::InvalidArgumentError(
          absl::StrCat("previous.frame_id = ", state.previous().frame_id(),
                       " is below the last held frame id ", *last_held_id));
    }
    if (state.previous().frame_id() > state.last_frame_id()) {
      return absl::InvalidArgumentError(
          absl::StrCat("previous.frame_id = ", state.previous().frame_id(),
                       " is above last_frame_id = ", state.last_frame_id()));
    }
  } else if (last_held_id.has_value()) {
    return absl::InvalidArgumentError(
        "previous is absent although the detector holds informative frames");
  }
  if (state.has_window()) {
    const v1::TemporalWindowState& w = state.window();
    if (w.start_sequence() > w.end_sequence() || w.end_sequence() >= state.frames_accepted()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "window start_sequence = ", w.start_sequence(), ", end_sequence = ", w.end_sequence(),
          " must satisfy start <= end < frames_accepted = ", state.frames_accepted()));
    }
    if (static_cast<uint64_t>(state.reservoir_size()) >
        state.frames_accepted() - 1 - w.end_sequence()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "reservoir holds ", state.reservoir_size(), " frames but only ",
          state.frames_accepted() - 1 - w.end_sequence(), " arrived after window.end_sequence"));
    }
  }

  const v1::SlinkArrays& arrays = state.place_hierarchy();
  if (arrays.pointer_size() != state.place_frames_size()) {
    return absl::InvalidArgumentError(absl::StrCat("place_hierarchy has ", arrays.pointer_size(),
                                                   " points but place_frames has ",
                                                   state.place_frames_size()));
  }
  absl::StatusOr<SlinkHierarchy> hierarchy = SlinkHierarchy::FromArrays(
      std::vector<int>(arrays.pointer().begin(), arrays.pointer().end()),
      std::vector<double>(arrays.height().begin(), arrays.height().end()));
  if (!hierarchy.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("place_hierarchy: ", hierarchy.status().message()));
  }

  PlaceDetector detector(options);
  detector.frames_accepted_ = state.frames_accepted();
  if (state.has_last_frame_id()) detector.last_frame_id_ = state.last_frame_id();
  for (const v1::DetectorFrame& frame : state.place_frames()) {
    detector.place_.push_back(frame.frame_id());
    detector.place_descriptors_.emplace_back(frame.values().begin(), frame.values().end());
  }
  detector.place_hierarchy_ = *std::move(hierarchy);
  auto to_held = [](const v1::DetectorFrame& frame) {
    return HeldFrame{frame.frame_id(),
                     std::vector<float>(frame.values().begin(), frame.values().end())};
  };
  if (state.has_window()) {
    Window window{state.window().start_sequence(), state.window().end_sequence(), {}};
    for (const v1::DetectorFrame& frame : state.window().frames()) {
      window.frames.push_back(to_held(frame));
    }
    detector.window_ = std::move(window);
  }
  for (const v1::DetectorFrame& frame : state.reservoir()) {
    detector.reservoir_.push_back(to_held(frame));
  }
  if (state.has_previous()) {
    detector.previous_ = to_held(state.previous());
    detector.previous_has_hue_ = state.previous_has_hue();
  }
  detector.places_emitted_ = state.places_emitted();
  detector.places_discarded_ = state.places_discarded();
  detector.valid_windows_ = state.valid_windows();
  detector.noisy_windows_ = state.noisy_windows();
  for (const v1::DetectorFrame& frame : state.waiting_frames()) {
    detector.waiting_.push_back(to_held(frame));
  }
  detector.next_decision_ = state.next_decision_position();
  detector.change_first_ = state.change_first_position();
  detector.changes_.assign(state.changes().begin(), state.changes().end());
  detector.uninformative_run_ = state.uninformative_run();
  detector.view_sum_.assign(state.view_sum().begin(), state.view_sum().end());
  detector.view_count_ = state.view_count();
  return detector;
}

}  // namespace topos
