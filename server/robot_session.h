// RobotSession: one robot's Navigate session on one map — its place
// detector, its position in the frame stream, and its durable record.
//
// Frames go through DescribeFrame (decode -> descriptor) -> detector; a
// place the detector closes goes to MapWriter::ObserveAndCommit with this
// session's state and the place's thumbnail (made from one of its encoded
// frames, core/place_thumbnail.h), so a learned place, its thumbnail and
// the detector state that produced it are stored in one batch. A new session is stored (synced)
// before its SessionOpened event exists, so a client never holds a resume token the server could
// forget. Between places the session state is checkpointed every `checkpoint_interval` frames and
// when the stream ends; an Acknowledgement event follows each durable write. The detector's frames
// are stored once each (server/session_frames.h), so a checkpoint costs
// what changed, not the whole open place. Each FrameResult and FrameError
// is also published to the map's watchers that asked for them. After a dropped
// connection or a crash the session resumes from its last stored state: the
// client resends frames above last_processed_sequence_number, and frames at
// or below it are skipped as duplicates, so none is counted twice.
//
// Not thread-safe: one stream drives it from one task at a time. Attaches
// itself to the map (MapRuntime::sessions()) for its lifetime: a session is
// on one stream only.
#ifndef TOPOS_SERVER_ROBOT_SESSION_H_
#define TOPOS_SERVER_ROBOT_SESSION_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/place_detector.h"
#include "server/image_decoder.h"
#include "server/map_runtime.h"
#include "server/metrics.h"
#include "server/session_frames.h"
#include "server/thumbnail_candidates.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/navigate.pb.h"
#include "topos/v1/session.pb.h"

namespace topos::server {

struct SessionOptions {
  // Frames between session checkpoints when no place closes; >= 1.
  int checkpoint_interval = 16;
};

class RobotSession {
 public:
  // Opens a new session (empty resume_token; stored before this returns)
  // or resumes one. INVALID_ARGUMENT for a bad robot id or malformed token
  // (see ValidateOpenSession); NOT_FOUND for an unknown session;
  // PERMISSION_DENIED when the token's secret or robot do not match; ABORTED
  // while the session is attached to another stream; DATA_LOSS for a
  // corrupt stored session; the store's error when the new session cannot
  // be stored.
  static absl::StatusOr<std::unique_ptr<RobotSession>> Open(std::shared_ptr<MapRuntime> runtime,
                                                            const topos::v1::OpenSession& open,
                                                            const SessionOptions& options,
                                                            ServerMetrics* metrics);

  ~RobotSession();
  RobotSession(const RobotSession&) = delete;
  RobotSession& operator=(const RobotSession&) = delete;

  // The SessionOpened event for the client.
  topos::v1::NavigateEvent OpenedEvent() const;

  // Appends the session's stored decisions with a decision_id above
  // `after_id` (the client's last seen, OpenSession.last_decision_id), in
  // order, marked `replayed`. The store's errors.
  absl::Status ReplayDecisions(uint64_t after_id,
                               std::vector<topos::v1::NavigateEvent>* events) const;

  // Processes one frame, appending its events. Problems with the frame
  // become FrameError events and OK is returned; a non-OK status (storage
  // failure) means the session must end; its stored state is intact.
  absl::Status ProcessFrame(const topos::v1::Frame& frame, const ImageDecoder& decoder,
                            std::vector<topos::v1::NavigateEvent>* events);

  // Stores the session keeping its open place (when anything changed since
  // the last store) and acknowledges it. A non-OK status as ProcessFrame's.
  absl::Status StoreAndAcknowledge(std::vector<topos::v1::NavigateEvent>* events);

  // The detector took frames that Close(true) would close into a place or
  // drop: a run is under way.
  bool has_unfinished_run() const { return detector_.frames_accepted() > 0; }

  // The stream ended. `finish_stream` (the client half-closed): the current
  // place closes as at the end of a run; otherwise (cancelled, dropped) the
  // detector is kept as is for a resume. Either way the state is stored.
  absl::Status Close(bool finish_stream, std::vector<topos::v1::NavigateEvent>* events);

  const std::string& robot_id() const { return record_.robot_id(); }
  const std::string& session_id() const { return record_.session_id(); }
  uint64_t last_processed() const { return record_.last_processed_sequence_number(); }
  MapRuntime& runtime() const { return *runtime_; }

 private:
  RobotSession(std::shared_ptr<MapRuntime> runtime, topos::v1::SessionRecord record,
               PlaceDetector detector, SessionFrames frames, ThumbnailCandidates thumbnails,
               bool resumed, const SessionOptions& options, ServerMetrics* metrics);

  // The thumbnail of `place` from the kept candidate frames, if any is a
  // member (server/thumbnail_candidates.h).
  std::optional<topos::v1::PlaceThumbnailRecord> MakeThumbnail(const DetectedPlace& place) const;
  // Handles a place the detector closed (events + durable commit).
  absl::Status CommitPlace(const DetectedPlace& place,
                           std::vector<topos::v1::NavigateEvent>* events);
  // Stores the session state now (Store), then acknowledges it.
  absl::Status Checkpoint(bool sync, std::vector<topos::v1::NavigateEvent>* events);
  absl::Status Store(bool sync);
  // The session state to write: the record and the frame records that
  // changed since the last write (frames_.Commit() once it is durable).
  SessionWrite SnapshotWrite();
  // Appends a per-frame event (map, robot and time set here) and publishes
  // it to frame watchers.
  void AddFrameEvent(topos::v1::NavigateEvent event,
                     std::vector<topos::v1::NavigateEvent>* events) const;
  // An event of this session's map and robot, stamped now.
  topos::v1::NavigateEvent NewEvent() const;
  void AddAcknowledgement(std::vector<topos::v1::NavigateEvent>* events) const;

  std::shared_ptr<MapRuntime> runtime_;
  topos::v1::SessionRecord record_;
  PlaceDetector detector_;
  SessionFrames frames_;
  // Encoded frames of the open place its thumbnail may be made from; parked
  // in the map for the resume when the session leaves its stream.
  ThumbnailCandidates thumbnails_;
  const bool resumed_;
  const SessionOptions options_;
  ServerMetrics* const metrics_;
  // Frames processed since the last stored state (also owed to the map's
  // frame_count).
  int64_t unsaved_frames_ = 0;
  // Refused frames since the last store: they advance the acknowledgement
  // but are not map frames.
  int64_t unsaved_refusals_ = 0;
};

// True for `[A-Za-z0-9._-]{1,64}`.
bool IsValidRobotId(const std::string& robot_id);

// The checks of an OpenSession that need no storage: robot id, and the
// shape of a resume token. INVALID_ARGUMENT naming the field. (The map name
// is checked by ParseMapName.)
absl::Status ValidateOpenSession(const topos::v1::OpenSession& open);

}  // namespace topos::server

#endif  // TOPOS_SERVER_ROBOT_SESSION_H_
