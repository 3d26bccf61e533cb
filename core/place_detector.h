// PlaceDetector: incremental place detection on one robot's frame stream
// (thesis §1.2, §2.8.2; the original ROS code's per-frame state machine,
// with its bugs fixed).
//
// The stream is cut into places (maximal runs of coherent informative
// frames) separated by temporal windows (transitions). Each frame is pushed
// once; a place is handed back, with its subplaces, when the window that ends
// it closes, or at Finish().
//
// Definitions. k is the frame's stream position (0-based count of accepted
// frames of every kind; the caller's frame ids may have gaps and are only
// required to increase). `prev` is the last informative frame.
//   informative  value_mean > τ_μ AND value_variance > τ_σ (eq. 1.1).
//   κ_I          χ²(intensity block 0–499 of the frame, of prev), eq. 1.2.
//   κ_H          χ²(hue block 500–599 ...), only if both frames have hue.
//   coherent     κ_I <= τ_κ AND (κ_H <= τ_κHue, or hue not compared).
//   window       W = [start, end]: stream positions of its first and last
//                incoherent/uninformative frame, plus its informative frames.
//   reservoir R  coherent frames that arrived after W.end.
//
// Rules, per frame:
//   1. Bad input (descriptor length != descriptor_length, a NaN/Inf/negative value, a
//      non-finite value_mean/value_variance, frame id not above the last one)
//      is refused with INVALID_ARGUMENT and changes nothing.
//   2. Uninformative: never a member of a place, never `prev`. No window:
//      open W = [k, k]. Window open: W.end = k, and R joins W's frames
//      (those coherent frames were inside the transition after all).
//   3. Informative with no `prev` (the stream's first): status FIRST, and
//      handled as coherent (there is nothing to be incoherent with).
//   4. Coherent, no window: appended to the current place.
//   5. Coherent, window open, k − W.end <= τ_n: appended to R.
//   6. Coherent, window open, k − W.end > τ_n: the window closes.
//      a. Valid, W.end − W.start >= τ_w: the current place closes (rule 8);
//         a new place starts with R then this frame. W's frames are the
//         transition and belong to no place.
//      b. Noisy otherwise: the interruption was noise, so W's informative
//         frames, then R, then this frame are appended, in stream order, to
//         the place W interrupted.
//   7. Incoherent: no window: open W = [k, k] holding this frame. Window open:
//      W.end = k; R then this frame join W's frames. An incoherent frame is
//      never appended to a place directly.
//   8. Closing a place: at least τ_p frames -> emitted as a DetectedPlace
//      (frame ids, descriptors, mean, subplaces of core/subplaces.h with τ_d;
//      descriptors, mean and subplaces are of the place view, below);
//      fewer -> discarded, and FrameResult::discarded_place_frames says how
//      many frames were lost.
//   9. Finish(): the current place closes by rule 8; an open window and its
//      reservoir are dropped (a transition with nothing after it); the
//      detector then restarts as new (a new stream, frame ids may restart).
//
// Segmentation kViewChange (PlaceDetectorOptions::segmentation; the map
// defaults, a Topos extension) replaces rules 2-7. Let v_p be the place view
// of the p-th informative frame since the stream (or the last gap) began and
//   c(t) = 1 − ρ(mean(v_{t−W}, ..., v_{t−1}), mean(v_t, ..., v_{t+W−1}))
// the change between the W (change_window) frames before t and the W frames
// from t on, ρ the Pearson correlation.
//   V1. Bad input: as rule 1.
//   V2. Uninformative frames join no place and are not positions p. More
//       than τ_w of them in a row are a gap: the frames waiting for a
//       decision join the current place, which closes (rule 8), and the
//       change scores start afresh.
//   V3. The first informative frame has status FIRST, the others COHERENT.
//       Each waits 2W − 1 more informative frames for its decision: on the
//       arrival of frame p, frame t = p − 2W + 1 is decided (c is then known
//       on [t − W, t + W]); FrameResult::view_change is c(p − W + 1).
//   V4. t is a cut when c(t) > θ (change_threshold), c(t) is the largest c
//       on [t − W, t + W] (ties: the earliest) and the current place already
//       has τ_p frames: the current place closes (rule 8; window_close is
//       kValid) and t starts the next one. Otherwise t joins the current
//       place. No frame is a transition: places tile the informative frames.
//   V5. Finish(): the waiting frames join the current place, which closes by
//       rule 8; then the detector restarts as new.
// Why: on the synthetic site and GardensPoint the χ² coherency of
// consecutive bubble descriptors either never fires (a whole walk is one
// place) or fires on most frames; the mean views of two windows change
// little along a room or a stretch of path and much at doors and turns, and
// the change shows at the same spots by day and by night, so revisits are
// cut where the first walk was (EVALUATION.md, "Place detection").
//
// Stream mean (either segmentation; stream_mean_prior_frames = n0 > 0): the
// views an emitted place carries (descriptors, mean, subplace means) are the
// frames' place views minus S / (n + n0), S the sum and n the number of the
// place views of every informative frame of this stream so far (the
// subplace hierarchy is built on the views before the subtraction, which a
// common offset does not change; kViewChange's c compares the two window
// means minus the stream mean at the frame that computes it). Why: the frames of one walk share a look
// — night noise and lamp falloff, one side of a path, one camera — that
// correlates them with each other more than with the same spots seen
// another time, so a night place learned on a revisit attracts the next
// night places; subtracting the walk's own mean removes that shared part.
// The n0 pseudo-frames (of a constant view, which ρ ignores) keep the first
// places of a stream from subtracting their own mean. A robot that stays in
// one spot for long pulls the mean towards that spot.
//
// Deviations from the original ROS code and why:
//   - Rule 6b: the original put only R + this frame back, losing the noisy
//     window's informative frames.
//   - Rule 7: the original cleared R whenever an incoherent frame extended
//     the window, discarding coherent frames; here they stay with the
//     window, and reach the place if the window proves noisy.
//   - Rule 7: the original, on an incoherent frame exactly τ_n + 1 frames
//     after W.end, closed the window and opened a new one (a noisy close even
//     appended the incoherent frame to the place). Here an incoherent frame
//     always extends an open window: a window closes only on coherent
//     frames, after more than τ_n of them in a row, so one transition is not
//     split in two around a single frame.
//   - Rule 2: the original extended the window on an uninformative frame
//     regardless of τ_n; that is kept (and rule 7 now agrees with it). But it
//     left R alone there, so coherent frames seen before a dark frame later
//     started the next place although a transition frame followed them; here
//     R joins the window, exactly as on an incoherent extension.
//   - Rule 3: the original appended the first informative frame to the place
//     even while a window was open.
//   - χ² has an ε (core/chi_square.h), and the hue test is skipped for
//     frames without hue instead of comparing two blocks of zeros.
//   - value_mean/value_variance are taken as given; FrameFeatures defines
//     them on V / 255, the scale the thresholds assume (the original's
//     unnormalised V made the informativeness test never fire).
//   - τ_w and τ_n count stream positions, so uninformative frames count, as in
//     the original's frame counter; the caller's ids are labels only.
//
// Ownership and thread-safety: a plain value (copyable, movable) that owns
// copies of the descriptors it holds; not synchronised — one detector per
// robot stream, driven by one thread at a time.
#ifndef TOPOS_CORE_PLACE_DETECTOR_H_
#define TOPOS_CORE_PLACE_DETECTOR_H_

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/chi_square.h"
#include "core/detected_place.h"
#include "core/frame_features.h"
#include "core/slink.h"
#include "core/subplaces.h"

namespace topos {

namespace v1 {
class PlaceDetectorState;
}  // namespace v1

// How the stream is cut into places (see the rules above).
enum class Segmentation {
  kCoherency = 0,   // the thesis: rules 2-7
  kViewChange = 1,  // change points of the place view: rules V1-V5
};

// Thresholds; defaults are the original launch files' (Freiburg, original
// descriptor). τ_κ / τ_κHue were tuned for the original descriptor's scale.
// Field names follow topos.v1.DetectorConfig.
struct PlaceDetectorOptions {
  Segmentation segmentation = Segmentation::kCoherency;
  // kViewChange: W, frames on each side of a candidate cut (1..64), and θ,
  // the change c a cut must exceed (finite, >= 0).
  int change_window = 5;
  double change_threshold = 0.2;
  // n0 of the stream mean (above), >= 0; 0 leaves the views as they are.
  int stream_mean_prior_frames = 0;
  // τ_w: a window closes as valid (separating two places) when the span of
  // its incoherent/uninformative frames, end − start, is at least this. >= 0.
  int min_window_length = 3;
  // τ_n: an open window absorbs up to this many coherent frames after its
  // last incoherent one; the next coherent frame closes it. >= 0.
  int window_close_length = 1;
  // τ_p: places with fewer frames are discarded. >= 1.
  int min_place_frames = 15;
  // τ_κ: coherency threshold on χ² of the intensity block. Finite, >= 0.
  double intensity_coherency_threshold = 0.8;
  // τ_κHue: coherency threshold on χ² of the hue block. Finite, >= 0.
  double hue_coherency_threshold = 0.5;
  // τ_μ, τ_σ: a frame is informative iff value_mean > τ_μ and
  // value_variance > τ_σ. Finite.
  double min_value_mean = 0.1;
  double min_value_variance = 0.01;
  // τ_d: subplace clusters of at most this many frames are outliers. >= 0.
  int max_outlier_cluster_size = kDefaultSubplaceMinClusterExclusive;
  // ε of the χ² denominator. Finite, > 0.
  double chi_square_epsilon = kDefaultChiSquareEpsilon;

  // Values every frame's descriptor must have: kBubbleDescriptorLength, or
  // more when the descriptor has blocks after the bubbles (the gradient
  // block). >= kBubbleDescriptorLength, since coherency reads the bubbles.
  int descriptor_length = kBubbleDescriptorLength;
  // The place view: the values [place_view_begin, place_view_begin +
  // place_view_size()) of each frame are what a detected place carries (its
  // descriptors, mean and subplaces) and hence what the place memory learns
  // and recognises. Coherency always uses the intensity and hue blocks.
  // place_view_length 0 = to the end of the descriptor. The thesis: the
  // whole bubble descriptor; the map defaults: the gradient block
  // (core/pipeline_options.h).
  int place_view_begin = 0;
  int place_view_length = 0;
  int place_view_size() const {
    return place_view_length > 0 ? place_view_length : descriptor_length - place_view_begin;
  }
  // The place view of a descriptor of descriptor_length values.
  std::span<const float> PlaceView(std::span<const float> descriptor) const {
    return descriptor.subspan(place_view_begin, place_view_size());
  }

  // OK, or INVALID_ARGUMENT naming the first offending field.
  absl::Status Validate() const;
};

enum class FrameStatus {
  kFirst,          // the stream's first informative frame
  kCoherent,       // coherent with the previous informative frame
  kIncoherent,     // informative but not coherent
  kUninformative,  // fails eq. 1.1
};

const char* FrameStatusName(FrameStatus status);

enum class WindowClose {
  kNone,   // no window closed on this frame
  kValid,  // a valid window closed: the place before it ended (rule 6a)
  kNoisy,  // a noisy window closed back into the place (rule 6b)
};

struct FrameResult {
  FrameStatus status = FrameStatus::kUninformative;
  bool informative = false;
  // κ_I and κ_H against the previous informative frame; 0 unless computed
  // (status kCoherent or kIncoherent; κ_H only when hue_compared).
  double intensity_distance = 0.0;
  double hue_distance = 0.0;
  bool hue_compared = false;
  // Whether a window is open after this frame.
  bool window_open = false;
  WindowClose window_close = WindowClose::kNone;
  // The place that closed on this frame, if it had at least τ_p frames.
  std::optional<DetectedPlace> closed_place;
  // Frames of a place that closed on this frame with fewer than τ_p frames.
  int discarded_place_frames = 0;
  // kViewChange: c(p − W + 1), computed on this frame (0 when none is).
  double view_change = 0.0;
};

struct FinishResult {
  std::optional<DetectedPlace> closed_place;
  int discarded_place_frames = 0;
  // Informative frames of the open window and its reservoir, dropped.
  int dropped_window_frames = 0;
};

class PlaceDetector {
 public:
  // INVALID_ARGUMENT if the options do not validate.
  static absl::StatusOr<PlaceDetector> Create(const PlaceDetectorOptions& options);

  // Restores a detector saved by ToProto(). Every field is validated against
  // `options` and the invariants of the rules above; a corrupt or
  // inconsistent state gives INVALID_ARGUMENT naming the field.
  static absl::StatusOr<PlaceDetector> FromProto(const PlaceDetectorOptions& options,
                                                 const v1::PlaceDetectorState& state);

  // Processes one frame (rules 1–8). On error nothing changes.
  absl::StatusOr<FrameResult> Push(uint64_t frame_id, const FrameFeatures& features);

  // Ends the stream (rule 9) and resets the detector.
  FinishResult Finish();

  // The whole state, for FromProto().
  v1::PlaceDetectorState ToProto() const;

  const PlaceDetectorOptions& options() const { return options_; }
  // Frames of the current (open) place.
  int current_place_size() const { return static_cast<int>(place_.size()); }
  bool window_open() const { return window_.has_value(); }
  uint64_t frames_accepted() const { return frames_accepted_; }
  uint64_t places_emitted() const { return places_emitted_; }
  uint64_t places_discarded() const { return places_discarded_; }
  uint64_t valid_windows() const { return valid_windows_; }
  uint64_t noisy_windows() const { return noisy_windows_; }

 private:
  // An informative frame held by the detector: the place view of its
  // descriptor (`previous_`: the whole descriptor).
  struct HeldFrame {
    uint64_t frame_id = 0;
    std::vector<float> descriptor;
  };
  struct Window {
    uint64_t start = 0;  // stream positions
    uint64_t end = 0;
    std::vector<HeldFrame> frames;
  };

  explicit PlaceDetector(const PlaceDetectorOptions& options) : options_(options) {}

  absl::Status ValidateFrame(uint64_t frame_id, const FrameFeatures& features) const;
  void AppendToPlace(HeldFrame frame);
  // Moves the reservoir, in order, to the end of `out`.
  void DrainReservoirInto(std::vector<HeldFrame>* out);
  // Rule 8: closes the current place into `result` and starts an empty one.
  void ClosePlace(std::optional<DetectedPlace>* closed, int* discarded);
  // kViewChange: rules V2-V4 for an informative frame (place_view_detector.cc).
  void PushViewChange(HeldFrame frame, FrameResult* result);
  // kViewChange: the waiting frames join the current place, which closes;
  // the change scores start afresh.
  void FlushViewChange(std::optional<DetectedPlace>* closed, int* discarded);
  // Adds a place view to the stream mean.
  void AddToStreamMean(std::span<const float> view);

  PlaceDetectorOptions options_;
  uint64_t frames_accepted_ = 0;
  std::optional<uint64_t> last_frame_id_;
  // The current place: frame ids and descriptors in stream order, and their
  // subplace hierarchy, grown one frame at a time.
  std::vector<uint64_t> place_;
  std::vector<std::vector<float>> place_descriptors_;
  SlinkHierarchy place_hierarchy_;
  std::optional<Window> window_;
  std::vector<HeldFrame> reservoir_;
  std::optional<HeldFrame> previous_;
  bool previous_has_hue_ = false;
  // kViewChange: the informative frames waiting for their decision (at most
  // 2W − 1, stream order), the position of the next frame to decide, and
  // c(u) for u = change_first_ .. (positions since the last gap).
  std::vector<HeldFrame> waiting_;
  uint64_t next_decision_ = 0;
  uint64_t change_first_ = 0;
  std::vector<double> changes_;
  uint64_t uninformative_run_ = 0;
  // Stream mean: sum and count of the informative frames' place views.
  std::vector<double> view_sum_;
  uint64_t view_count_ = 0;
  uint64_t places_emitted_ = 0;
  uint64_t places_discarded_ = 0;
  uint64_t valid_windows_ = 0;
  uint64_t noisy_windows_ = 0;
};

}  // namespace topos

#endif  // TOPOS_CORE_PLACE_DETECTOR_H_
