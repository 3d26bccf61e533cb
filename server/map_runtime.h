// MapRuntime: one map, live — what it computes with (its pipeline options
// and descriptor extractor) and the parts that serve it:
//
//   writer()    the single writer of its memory and records, and the
//               consistent reads of that memory (server/map_writer.h)
//   watchers()  its WatchMap clients (server/map_watchers.h)
//   sessions()  which of its sessions are attached to a stream
//               (server/session_attachments.h)
//   parked_thumbnails()  thumbnail candidates of sessions waiting for a
//               resume (server/parked_thumbnails.h)
//
// and the reads that need no memory: stored sessions and a whole-map export,
// straight from the store.
//
// Locking: none of its own; its fields are fixed after Load, and each part
// states its own rule. The parts' locks are never held together: events
// are published after the writer's lock is released.
//
// Ownership: owned by the MapRegistry (shared with the streams using the
// map); borrows the store and metrics, which outlive it. Thread-safe.
#ifndef TOPOS_SERVER_MAP_RUNTIME_H_
#define TOPOS_SERVER_MAP_RUNTIME_H_

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/descriptor_extractor.h"
#include "core/pipeline_options.h"
#include "server/image_decoder.h"
#include "server/map_watchers.h"
#include "server/map_writer.h"
#include "server/metrics.h"
#include "server/parked_thumbnails.h"
#include "server/session_attachments.h"
#include "storage/map_store.h"
#include "topos/v1/detector_state.pb.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/session.pb.h"

namespace topos::server {

class MapRuntime {
 public:
  // Loads map `map_id` and its memory from `store`. NOT_FOUND; DATA_LOSS
  // (corrupt or inconsistent records, a stored config this build cannot
  // use); FAILED_PRECONDITION (the map's descriptors are not this build's,
  // see MapPipelineOf).
  static absl::StatusOr<std::unique_ptr<MapRuntime>> Load(const std::string& map_id,
                                                          storage::MapStore* store,
                                                          ServerMetrics* metrics);

  const std::string& map_id() const { return map_id_; }
  // `maps/{map}`.
  const std::string& name() const { return name_; }
  const PipelineOptions& options() const { return options_; }
  const DescriptorExtractor& extractor() const { return *extractor_; }
  // How its frames are decoded: at reduced scale where the descriptor's
  // working width allows (server/image_decoder.h).
  const DecodeOptions& decode_options() const { return decode_options_; }

  MapWriter& writer() const { return *writer_; }
  MapWatchers& watchers() const { return *watchers_; }
  SessionAttachments& sessions() const { return *sessions_; }
  ParkedThumbnails& parked_thumbnails() const { return *parked_thumbnails_; }

  // The stored session `session_id`, if any.
  absl::StatusOr<std::optional<topos::v1::SessionRecord>> LoadSession(
      const std::string& session_id) const;
  // records::ReadSessionDecisions of session `session_id`.
  absl::StatusOr<std::vector<topos::v1::NavigateEvent>> LoadSessionDecisions(
      const std::string& session_id, uint64_t after_id, uint64_t upto_id) const;
  // The stored frames of session `session_id` (server/session_frames.h).
  absl::StatusOr<std::map<uint64_t, topos::v1::DetectorFrame>> LoadSessionFrames(
      const std::string& session_id) const;

  // Every record of the map, from one store snapshot. Takes no lock: every
  // change of the map is one atomic batch (records, session, event and Map
  // together), so a snapshot is always a state the map was in, and writers
  // are never held up by it.
  absl::StatusOr<topos::v1::MapArchive> Export() const;

 private:
  MapRuntime(std::string map_id, storage::MapStore* store);

  const std::string map_id_;
  const std::string name_;
  storage::MapStore* const store_;
  PipelineOptions options_;
  std::unique_ptr<DescriptorExtractor> extractor_;
  DecodeOptions decode_options_;
  std::unique_ptr<MapWriter> writer_;
  std::unique_ptr<MapWatchers> watchers_;
  std::unique_ptr<SessionAttachments> sessions_;
  std::unique_ptr<ParkedThumbnails> parked_thumbnails_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_MAP_RUNTIME_H_
