#include "server/robot_session.h"

#include <random>
#include <utility>

#include "absl/cleanup/cleanup.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/field_status.h"
#include "base/status_macros.h"
#include "base/stopwatch.h"
#include "google/protobuf/util/time_util.h"
#include "server/describe_frame.h"
#include "server/navigate_events.h"
#include "core/place_thumbnail.h"
#include "server/resource_names.h"
#include "topos/v1/detector_state.pb.h"

namespace topos::server {
namespace {

using google::protobuf::util::TimeUtil;

std::string RandomHex(int bytes) {
  static thread_local std::random_device device;
  std::string out;
  for (int i = 0; i < bytes; i += 4) {
    absl::StrAppend(&out, absl::StrFormat("%08x", static_cast<uint32_t>(device())));
  }
  return out.substr(0, 2 * bytes);
}

// Constant-time comparison, so the token check leaks no prefix length.
bool SecretEquals(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

}  // namespace

bool IsValidRobotId(const std::string& robot_id) {
  if (robot_id.empty() || robot_id.size() > 64) return false;
  for (char c : robot_id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

absl::Status ValidateOpenSession(const topos::v1::OpenSession& open) {
  if (!IsValidRobotId(open.robot_id())) {
    return InvalidField("open.robot_id", "must match [A-Za-z0-9._-]{1,64}");
  }
  const std::string& token = open.resume_token();
  if (!token.empty()) {
    const size_t dot = token.find('.');
    if (dot == std::string::npos || dot == 0 || token.size() > 128) {
      return InvalidField("open.resume_token", "is not a token this server issued");
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<RobotSession>> RobotSession::Open(
    std::shared_ptr<MapRuntime> runtime, const topos::v1::OpenSession& open,
    const SessionOptions& options, ServerMetrics* metrics) {
  TOPOS_RETURN_IF_ERROR(ValidateOpenSession(open));
  TOPOS_RETURN_IF_ERROR(runtime->writer().CheckWritable());  // a map moving away
  topos::v1::SessionRecord record;
  std::optional<PlaceDetector> detector;
  std::optional<SessionFrames> frames;
  std::optional<ThumbnailCandidates> thumbnails;
  const bool resumed = !open.resume_token().empty();
  if (!resumed) {
    record.set_session_id(RandomHex(8));
    record.set_robot_id(open.robot_id());
    record.set_resume_token(absl::StrCat(record.session_id(), ".", RandomHex(16)));
    TOPOS_ASSIGN_OR_RETURN(PlaceDetector fresh, PlaceDetector::Create(runtime->options().detector));
    detector.emplace(std::move(fresh));
    frames.emplace(record.session_id());
  } else {
    const std::string& token = open.resume_token();
    const std::string session_id = token.substr(0, token.find('.'));
    // Attach before loading: the session's previous stream stores its final
    // state before it detaches, so once attached, the stored state is the
    // last one. Loading first could pick up an older state while that
    // stream is still committing, and re-process frames it had stored.
    TOPOS_RETURN_IF_ERROR(runtime->sessions().Attach(session_id));
    absl::Cleanup detach_on_error = [&runtime, &session_id] {
      runtime->sessions().Detach(session_id);
    };
    TOPOS_ASSIGN_OR_RETURN(std::optional<topos::v1::SessionRecord> stored,
                           runtime->LoadSession(session_id));
    if (!stored.has_value()) {
      return FieldError(absl::StatusCode::kNotFound, "open.resume_token",
                        "names no session of this map");
    }
    if (!SecretEquals(stored->resume_token(), token) || stored->robot_id() != open.robot_id()) {
      return FieldError(absl::StatusCode::kPermissionDenied, "open.resume_token",
                        "does not match the session's token or robot");
    }
    topos::v1::PlaceDetectorState state;
    if (!state.ParseFromString(stored->detector_state())) {
      return absl::DataLossError(
          absl::StrCat("stored detector state of session ", session_id, " does not parse"));
    }
    frames.emplace(session_id);
    TOPOS_ASSIGN_OR_RETURN(auto stored_frames, runtime->LoadSessionFrames(session_id));
    TOPOS_RETURN_IF_ERROR(frames->Join(stored_frames, &state));
    absl::StatusOr<PlaceDetector> restored =
        PlaceDetector::FromProto(runtime->options().detector, state);
    if (!restored.ok()) {
      return absl::DataLossError(absl::StrCat("stored detector state of session ", session_id,
                                              " is invalid: ", restored.status().message()));
    }
    detector.emplace(*std::move(restored));
    record = *std::move(stored);
    // Parked by the stream before this one before it detached.
    thumbnails = runtime->parked_thumbnails().Take(session_id);
    if (thumbnails.has_value()) thumbnails->DropAfter(record.last_processed_sequence_number());
    std::move(detach_on_error).Cancel();
  }
  if (!resumed) TOPOS_RETURN_IF_ERROR(runtime->sessions().Attach(record.session_id()));
  // From here the session is attached; the destructor detaches it.
  std::unique_ptr<RobotSession> session(new RobotSession(
      std::move(runtime), std::move(record), *std::move(detector), *std::move(frames),
      std::move(thumbnails).value_or(ThumbnailCandidates()), resumed, options, metrics));
  // Durable before the SessionOpened event (and its token) can be sent: a
  // crash right after the client got the token must not leave a token the
  // server does not know.
  if (!resumed) TOPOS_RETURN_IF_ERROR(session->Store(/*sync=*/true));
  return session;
}

RobotSession::RobotSession(std::shared_ptr<MapRuntime> runtime, topos::v1::SessionRecord record,
                           PlaceDetector detector, SessionFrames frames,
                           ThumbnailCandidates thumbnails, bool resumed,
                           const SessionOptions& options, ServerMetrics* metrics)
    : runtime_(std::move(runtime)),
      record_(std::move(record)),
      detector_(std::move(detector)),
      frames_(std::move(frames)),
      thumbnails_(std::move(thumbnails)),
      resumed_(resumed),
      options_(options),
      metrics_(metrics) {}

RobotSession::~RobotSession() {
  // An open place kept for a resume keeps its candidates too: parked before
  // the detach, so the resume that can attach next finds them.
  if (has_unfinished_run()) {
    runtime_->parked_thumbnails().Park(record_.session_id(), std::move(thumbnails_));
  }
  runtime_->sessions().Detach(record_.session_id());
}

topos::v1::NavigateEvent RobotSession::NewEvent() const {
  return server::NewEvent(runtime_->map_id(), record_.robot_id());
}

topos::v1::NavigateEvent RobotSession::OpenedEvent() const {
  topos::v1::NavigateEvent event = NewEvent();
  auto* opened = event.mutable_session_opened();
  opened->set_session(SessionName(runtime_->map_id(), record_.session_id()));
  opened->set_resume_token(record_.resume_token());
  opened->set_resumed(resumed_);
  opened->set_last_processed_sequence_number(record_.last_processed_sequence_number());
  opened->set_descriptor_fingerprint(runtime_->extractor().fingerprint());
  return event;
}

absl::Status RobotSession::ReplayDecisions(uint64_t after_id,
                                           std::vector<topos::v1::NavigateEvent>* events) const {
  if (record_.last_decision_id() <= after_id) return absl::OkStatus();
  TOPOS_ASSIGN_OR_RETURN(
      std::vector<topos::v1::NavigateEvent> decisions,
      runtime_->LoadSessionDecisions(record_.session_id(), after_id, record_.last_decision_id()));
  for (topos::v1::NavigateEvent& event : decisions) {
    event.set_replayed(true);
    events->push_back(std::move(event));
  }
  return absl::OkStatus();
}

void RobotSession::AddAcknowledgement(std::vector<topos::v1::NavigateEvent>* events) const {
  topos::v1::NavigateEvent event = NewEvent();
  event.mutable_acknowledgement()->set_sequence_number(record_.last_processed_sequence_number());
  events->push_back(std::move(event));
}

SessionWrite RobotSession::SnapshotWrite() {
  SessionWrite write;
  write.record = record_;
  topos::v1::PlaceDetectorState state = detector_.ToProto();
  frames_.Split(&state, &write.frame_writes);
  write.record.set_detector_state(state.SerializeAsString());
  *write.record.mutable_update_time() = TimeUtil::GetCurrentTime();
  return write;
}

absl::Status RobotSession::Store(bool sync) {
  TOPOS_RETURN_IF_ERROR(runtime_->writer().CommitSession(SnapshotWrite(), unsaved_frames_, sync));
  frames_.Commit();
  unsaved_frames_ = 0;
  unsaved_refusals_ = 0;
  return absl::OkStatus();
}

absl::Status RobotSession::Checkpoint(bool sync, std::vector<topos::v1::NavigateEvent>* events) {
  TOPOS_RETURN_IF_ERROR(Store(sync));
  AddAcknowledgement(events);
  return absl::OkStatus();
}

void RobotSession::AddFrameEvent(topos::v1::NavigateEvent event,
                                 std::vector<topos::v1::NavigateEvent>* events) const {
  event.MergeFrom(NewEvent());
  if (runtime_->watchers().has_frame_watchers()) runtime_->watchers().PublishFrameEvent(event);
  events->push_back(std::move(event));
}

std::optional<topos::v1::PlaceThumbnailRecord> RobotSession::MakeThumbnail(
    const DetectedPlace& place) const {
  const ThumbnailCandidates::Candidate* frame = thumbnails_.Choose(place);
  if (frame == nullptr) return std::nullopt;
  // The frame decoded once already (DescribeFrame), so this fails only
  // where OpenCV's reduced decode does; the place is then shown without one.
  absl::StatusOr<std::string> jpeg = MakeThumbnailJpeg(frame->encoded);
  if (!jpeg.ok()) return std::nullopt;
  topos::v1::PlaceThumbnailRecord thumbnail;
  thumbnail.set_jpeg(*std::move(jpeg));
  thumbnail.set_sequence_number(frame->sequence_number);
  return thumbnail;
}

absl::Status RobotSession::CommitPlace(const DetectedPlace& place,
                                       std::vector<topos::v1::NavigateEvent>* events) {
  topos::v1::NavigateEvent detected = NewEvent();
  SetPlaceDetected(place, &detected);
  // Made before the map's lock is taken, for every closed place: whether it
  // is learned (and the thumbnail kept) is only known under the lock.
  const std::optional<topos::v1::PlaceThumbnailRecord> thumbnail = MakeThumbnail(place);
  TOPOS_ASSIGN_OR_RETURN(
      CommittedDecision committed,
      runtime_->writer().ObserveAndCommit(place, record_.robot_id(), SnapshotWrite(),
                                          unsaved_frames_, thumbnail ? &*thumbnail : nullptr));
  if (!place.frame_ids.empty()) thumbnails_.DropThrough(place.frame_ids.back());
  record_.set_previous_place_id(committed.decision.place_id);  // as stored with the decision
  record_.set_last_decision_id(committed.event.decision_id());
  record_.set_path_place_id(committed.decision.path_place_id);
  record_.set_path_from_id(committed.decision.path_from_id);
  record_.set_path_length(committed.decision.path_length);
  frames_.Commit();
  unsaved_frames_ = 0;
  unsaved_refusals_ = 0;
  runtime_->watchers().Publish(detected);
  runtime_->watchers().Publish(committed.event);
  events->push_back(std::move(detected));
  events->push_back(std::move(committed.event));
  AddAcknowledgement(events);
  return absl::OkStatus();
}

absl::Status RobotSession::ProcessFrame(const topos::v1::Frame& frame, const ImageDecoder& decoder,
                                        std::vector<topos::v1::NavigateEvent>* events) {
  // A map that stopped taking writes ends the stream now, not at the next
  // checkpoint: the frame is not processed, so the robot re-sends it.
  TOPOS_RETURN_IF_ERROR(runtime_->writer().CheckWritable());
  const Stopwatch stopwatch;
  auto frame_error = [&](const absl::Status& status) {
    AddFrameEvent(FrameErrorEvent(frame.sequence_number(), status), events);
    metrics_->CountFrame("error");
  };
  // A refused frame (bad bytes, wrong size, wrong descriptor) is handled:
  // re-sending it cannot help, so it counts as processed and the next
  // acknowledgement covers it. Otherwise a client that keeps unacknowledged
  // frames for re-sending would stall behind a run of refused frames. Only
  // the next expected number moves the position, though: a refused frame
  // numbered far ahead (2^64 - 1) would otherwise make every later frame a
  // DUPLICATE. Beyond a gap it is refused and the position stays.
  auto refuse = [&](const absl::Status& status) {
    frame_error(status);
    if (frame.sequence_number() != record_.last_processed_sequence_number() + 1) {
      return absl::OkStatus();
    }
    record_.set_last_processed_sequence_number(frame.sequence_number());
    ++unsaved_refusals_;
    if (unsaved_frames_ + unsaved_refusals_ >= options_.checkpoint_interval) {
      return Checkpoint(/*sync=*/true, events);
    }
    return absl::OkStatus();
  };
  auto frame_result = [&](topos::v1::FrameStatus status, const FrameResult* result) {
    topos::v1::NavigateEvent event;
    auto* r = event.mutable_frame_result();
    r->set_sequence_number(frame.sequence_number());
    r->set_status(status);
    if (result != nullptr) {
      r->set_intensity_distance(static_cast<float>(result->intensity_distance));
      r->set_hue_distance(static_cast<float>(result->hue_distance));
    }
    *r->mutable_processing_time() = TimeUtil::NanosecondsToDuration(stopwatch.nanoseconds());
    AddFrameEvent(std::move(event), events);
  };

  if (frame.sequence_number() == 0) {
    frame_error(InvalidField("frame.sequence_number", "must be at least 1"));
    return absl::OkStatus();
  }
  if (frame.sequence_number() <= record_.last_processed_sequence_number()) {
    frame_result(topos::v1::FRAME_STATUS_DUPLICATE, nullptr);
    metrics_->CountFrame("duplicate");
    return absl::OkStatus();
  }
  absl::StatusOr<FrameFeatures> features =
      DescribeFrame(frame, runtime_->extractor(), decoder, runtime_->decode_options(), "frame",
                    metrics_);
  if (!features.ok()) return refuse(features.status());
  const Stopwatch detect;
  absl::StatusOr<FrameResult> result = detector_.Push(frame.sequence_number(), *features);
  metrics_->ObserveStage(Stage::kDetect, detect.seconds());
  if (!result.ok()) return refuse(InvalidField("frame", std::string(result.status().message())));
  record_.set_last_processed_sequence_number(frame.sequence_number());
  ++unsaved_frames_;
  if (result->informative && frame.has_encoded_image()) {
    thumbnails_.Offer(frame.sequence_number(), frame.encoded_image().data());
  }
  // Label values in lower case, like "duplicate" and "error".
  metrics_->CountFrame(absl::AsciiStrToLower(FrameStatusName(result->status)));
  frame_result(FrameStatusProto(result->status), &*result);
  if (result->closed_place.has_value()) return CommitPlace(*result->closed_place, events);
  if (unsaved_frames_ >= options_.checkpoint_interval) return Checkpoint(/*sync=*/true, events);
  return absl::OkStatus();
}

absl::Status RobotSession::StoreAndAcknowledge(std::vector<topos::v1::NavigateEvent>* events) {
  if (unsaved_frames_ == 0 && unsaved_refusals_ == 0) {
    AddAcknowledgement(events);  // the stored state is the current one
    return absl::OkStatus();
  }
  return Checkpoint(/*sync=*/true, events);
}

absl::Status RobotSession::Close(bool finish_stream,
                                 std::vector<topos::v1::NavigateEvent>* events) {
  if (finish_stream) {
    FinishResult finished = detector_.Finish();
    if (finished.closed_place.has_value()) return CommitPlace(*finished.closed_place, events);
  }
  return Checkpoint(/*sync=*/true, events);
}

}  // namespace topos::server
