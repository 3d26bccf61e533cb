#include "core/place_detector.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <utility>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"

namespace topos {
namespace {

absl::Status CheckNonNegative(const char* field, int value) {
  if (value < 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, " = ", value, ", must be >= 0"));
  }
  return absl::OkStatus();
}

absl::Status CheckFiniteNonNegative(const char* field, double value) {
  if (!std::isfinite(value) || value < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " = ", value, ", must be finite and >= 0"));
  }
  return absl::OkStatus();
}

std::span<const float> IntensityBlock(const std::vector<float>& d) {
  return std::span<const float>(d).subspan(kIntensityBlockBegin, kIntensityBlockLength);
}

std::span<const float> HueBlock(const std::vector<float>& d) {
  return std::span<const float>(d).subspan(kHueBlockBegin, kHueBlockLength);
}

}  // namespace

absl::Status PlaceDetectorOptions::Validate() const {
  if (segmentation != Segmentation::kCoherency && segmentation != Segmentation::kViewChange) {
    return absl::InvalidArgumentError(absl::StrCat(
        "segmentation = ", static_cast<int>(segmentation), " is not a segmentation"));
  }
  if (change_window < 1 || change_window > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("change_window = ", change_window, ", must be in [1, 64]"));
  }
  TOPOS_RETURN_IF_ERROR(CheckFiniteNonNegative("change_threshold", change_threshold));
  TOPOS_RETURN_IF_ERROR(CheckNonNegative("stream_mean_prior_frames", stream_mean_prior_frames));
  TOPOS_RETURN_IF_ERROR(CheckNonNegative("min_window_length (tau_w)", min_window_length));
  TOPOS_RETURN_IF_ERROR(CheckNonNegative("window_close_length (tau_n)", window_close_length));
  if (min_place_frames < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_place_frames (tau_p) = ", min_place_frames, ", must be >= 1"));
  }
  TOPOS_RETURN_IF_ERROR(CheckFiniteNonNegative("intensity_coherency_threshold (tau_kappa)",
                                               intensity_coherency_threshold));
  TOPOS_RETURN_IF_ERROR(
      CheckFiniteNonNegative("hue_coherency_threshold (tau_kappaHue)", hue_coherency_threshold));
  if (!std::isfinite(min_value_mean)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_value_mean (tau_mu) = ", min_value_mean, ", must be finite"));
  }
  if (!std::isfinite(min_value_variance)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_value_variance (tau_sigma) = ", min_value_variance, ", must be finite"));
  }
  TOPOS_RETURN_IF_ERROR(
      CheckNonNegative("max_outlier_cluster_size (tau_d)", max_outlier_cluster_size));
  if (!std::isfinite(chi_square_epsilon) || chi_square_epsilon <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("chi_square_epsilon = ", chi_square_epsilon, ", must be finite and > 0"));
  }
  if (descriptor_length < kBubbleDescriptorLength) {
    return absl::InvalidArgumentError(absl::StrCat("descriptor_length = ", descriptor_length,
                                                   ", must be >= ", kBubbleDescriptorLength));
  }
  if (place_view_begin < 0 || place_view_length < 0 ||
      place_view_begin >= descriptor_length ||
      place_view_length > descriptor_length - place_view_begin) {
    return absl::InvalidArgumentError(absl::StrCat(
        "place view [", place_view_begin, ", +", place_view_length,
        ") (place_view_begin, place_view_length) must lie inside the descriptor of ",
        descriptor_length, " values"));
  }
  return absl::OkStatus();
}

const char* FrameStatusName(FrameStatus status) {
  switch (status) {
    case FrameStatus::kFirst:
      return "FIRST";
    case FrameStatus::kCoherent:
      return "COHERENT";
    case FrameStatus::kIncoherent:
      return "INCOHERENT";
    case FrameStatus::kUninformative:
      return "UNINFORMATIVE";
  }
  return "UNKNOWN";
}

absl::StatusOr<PlaceDetector> PlaceDetector::Create(const PlaceDetectorOptions& options) {
  TOPOS_RETURN_IF_ERROR(options.Validate());
  return PlaceDetector(options);
}

absl::Status PlaceDetector::ValidateFrame(uint64_t frame_id, const FrameFeatures& features) const {
  if (last_frame_id_.has_value() && frame_id <= *last_frame_id_) {
    return absl::InvalidArgumentError(absl::StrCat("frame_id ", frame_id,
                                                   " is not above the last frame id ",
                                                   *last_frame_id_, " (ids must increase)"));
  }
  return ValidateFrameFeatures(features, options_.descriptor_length);
}

void PlaceDetector::AppendToPlace(HeldFrame frame) {
  InsertDescriptor(place_descriptors_, frame.descriptor, &place_hierarchy_);
  place_.push_back(frame.frame_id);
  place_descriptors_.push_back(std::move(frame.descriptor));
}

void PlaceDetector::DrainReservoirInto(std::vector<HeldFrame>* out) {
  for (HeldFrame& frame : reservoir_) out->push_back(std::move(frame));
  reservoir_.clear();
}

void PlaceDetector::ClosePlace(std::optional<DetectedPlace>* closed, int* discarded) {
  const int n = static_cast<int>(place_.size());
  if (n == 0) return;
  if (n >= options_.min_place_frames) {
    absl::StatusOr<DetectedPlace> place =
        AssemblePlace(std::move(place_), std::move(place_descriptors_), place_hierarchy_,
                      options_.max_outlier_cluster_size);
    if (!place.ok()) {
      // The hierarchy is grown with the place and τ_d is validated, so this
      // cannot happen.
      std::fprintf(stderr, "PlaceDetector: impossible subplace error: %s\n",
                   place.status().ToString().c_str());
      std::abort();
    }
    DetectedPlace assembled = *std::move(place);
    if (options_.stream_mean_prior_frames > 0) {
      const double count = static_cast<double>(view_count_ + options_.stream_mean_prior_frames);
      std::vector<float> shift(view_sum_.size());
      for (size_t i = 0; i < shift.size(); ++i) shift[i] = static_cast<float>(view_sum_[i] / count);
      auto subtract = [&](std::vector<float>& v) {
        for (size_t i = 0; i < v.size(); ++i) v[i] -= shift[i];
      };
      for (std::vector<float>& d : assembled.descriptors) subtract(d);
      subtract(assembled.mean);
      for (Subplace& sp : assembled.subplaces) subtract(sp.mean);
    }
    *closed = std::move(assembled);
    ++places_emitted_;
  } else {
    *discarded = n;
    ++places_discarded_;
  }
  place_.clear();
  place_descriptors_.clear();
  place_hierarchy_ = SlinkHierarchy();
}

absl::StatusOr<FrameResult> PlaceDetector::Push(uint64_t frame_id, const FrameFeatures& features) {
  TOPOS_RETURN_IF_ERROR(ValidateFrame(frame_id, features));
  // From here on nothing can fail, so an error above leaves the state as it
  // was (rule 1).
  const uint64_t k = frames_accepted_;
  FrameResult result;
  result.informative = features.value_mean > options_.min_value_mean &&
                       features.value_variance > options_.min_value_variance;

  if (options_.segmentation == Segmentation::kViewChange) {
    if (!result.informative) {  // rule V2
      result.status = FrameStatus::kUninformative;
      if (++uninformative_run_ == static_cast<uint64_t>(options_.min_window_length) + 1) {
        const bool held = !place_.empty() || !waiting_.empty();
        FlushViewChange(&result.closed_place, &result.discarded_place_frames);
        if (held) {
          result.window_close = WindowClose::kValid;
          ++valid_windows_;
        }
      }
    } else {
      uninformative_run_ = 0;
      result.status = previous_.has_value() ? FrameStatus::kCoherent : FrameStatus::kFirst;
      previous_ = HeldFrame{frame_id, features.descriptor};
      previous_has_hue_ = features.has_hue;
      const std::span<const float> view = options_.PlaceView(features.descriptor);
      AddToStreamMean(view);
      PushViewChange(HeldFrame{frame_id, std::vector<float>(view.begin(), view.end())}, &result);
    }
    ++frames_accepted_;
    last_frame_id_ = frame_id;
    return result;
  }

  if (!result.informative) {  // rule 2
    result.status = FrameStatus::kUninformative;
    if (window_.has_value()) {
      window_->end = k;
      DrainReservoirInto(&window_->frames);
    } else {
      window_ = Window{k, k, {}};
    }
  } else {
    bool coherent = true;
    if (!previous_.has_value()) {  // rule 3
      result.status = FrameStatus::kFirst;
    } else {
      result.intensity_distance =
          ChiSquareDistance(IntensityBlock(features.descriptor),
                            IntensityBlock(previous_->descriptor), options_.chi_square_epsilon);
      coherent = result.intensity_distance <= options_.intensity_coherency_threshold;
      result.hue_compared = features.has_hue && previous_has_hue_;
      if (result.hue_compared) {
        result.hue_distance =
            ChiSquareDistance(HueBlock(features.descriptor), HueBlock(previous_->descriptor),
                              options_.chi_square_epsilon);
        coherent = coherent && result.hue_distance <= options_.hue_coherency_threshold;
      }
      result.status = coherent ? FrameStatus::kCoherent : FrameStatus::kIncoherent;
    }
    previous_ = HeldFrame{frame_id, features.descriptor};
    previous_has_hue_ = features.has_hue;
    const std::span<const float> view = options_.PlaceView(features.descriptor);
    AddToStreamMean(view);
    HeldFrame frame{frame_id, std::vector<float>(view.begin(), view.end())};

    if (coherent) {
      if (!window_.has_value()) {  // rule 4
        AppendToPlace(std::move(frame));
      } else if (k - window_->end <= static_cast<uint64_t>(options_.window_close_length)) {
        reservoir_.push_back(std::move(frame));  // rule 5
      } else if (window_->end - window_->start >=
                 static_cast<uint64_t>(options_.min_window_length)) {  // rule 6a
        result.window_close = WindowClose::kValid;
        ++valid_windows_;
        ClosePlace(&result.closed_place, &result.discarded_place_frames);
        window_.reset();
        std::vector<HeldFrame> reservoir;
        reservoir.swap(reservoir_);
        for (HeldFrame& held : reservoir) AppendToPlace(std::move(held));
        AppendToPlace(std::move(frame));
      } else {  // rule 6b
        result.window_close = WindowClose::kNoisy;
        ++noisy_windows_;
        Window noisy = std::move(*window_);
        window_.reset();
        for (HeldFrame& held : noisy.frames) AppendToPlace(std::move(held));
        std::vector<HeldFrame> reservoir;
        reservoir.swap(reservoir_);
        for (HeldFrame& held : reservoir) AppendToPlace(std::move(held));
        AppendToPlace(std::move(frame));
      }
    } else {  // rule 7
      if (!window_.has_value()) {
        window_ = Window{k, k, {}};
      } else {
        window_->end = k;
        DrainReservoirInto(&window_->frames);
      }
      window_->frames.push_back(std::move(frame));
    }
  }
  result.window_open = window_.has_value();
  ++frames_accepted_;
  last_frame_id_ = frame_id;
  return result;
}

FinishResult PlaceDetector::Finish() {
  FinishResult result;
  if (options_.segmentation == Segmentation::kViewChange) {  // rule V5
    FlushViewChange(&result.closed_place, &result.discarded_place_frames);
    *this = PlaceDetector(options_);
    return result;
  }
  ClosePlace(&result.closed_place, &result.discarded_place_frames);
  if (window_.has_value()) {
    result.dropped_window_frames = static_cast<int>(window_->frames.size());
  }
  result.dropped_window_frames += static_cast<int>(reservoir_.size());
  *this = PlaceDetector(options_);
  return result;
}

}  // namespace topos
