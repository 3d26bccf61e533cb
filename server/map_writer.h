// MapWriter: the single writer of one map — its place memory, and every
// write of the map's records (server/map_records.h).
//
// Every change of the memory (Observe) and every write happens under the
// writer's exclusive lock, and the decision, the changed place/tree records,
// the session state, the event and the updated Map go to the store in ONE
// synced batch before the caller sends any event about it. So two robots
// detecting the same place at once are serialised, and the second is
// recognised against the place the first learned. When a write fails the
// memory is rebuilt from the store, so it never runs ahead of disk; when
// even that fails the writer refuses every later write.
//
// Locking: one reader/writer mutex, taken by every method (exclusive to
// write, shared to read) and released before it returns; nothing else is
// locked or called back while it is held. Readers see the memory as of the
// last durable write.
//
// Ownership: owned by the MapRuntime; borrows the store and metrics, which
// outlive it. Thread-safe.
#ifndef TOPOS_SERVER_MAP_WRITER_H_
#define TOPOS_SERVER_MAP_WRITER_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "core/detected_place.h"
#include "core/place_memory.h"
#include "server/metrics.h"
#include "server/place_views.h"
#include "storage/map_store.h"
#include "topos/v1/map.pb.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/memory_state.pb.h"
#include "topos/v1/navigate.pb.h"
#include "topos/v1/place.pb.h"
#include "topos/v1/session.pb.h"

namespace topos::server {

// A session's state as written: its record (detector state without frame
// values, see server/session_frames.h) and the puts and deletes of the
// frame records that changed since the session's previous write.
struct SessionWrite {
  topos::v1::SessionRecord record;
  std::vector<storage::RecordWrite> frame_writes;
};

// What the memory decided about one detected place, as committed.
struct CommittedDecision {
  Decision decision;
  // The PlaceLearned or PlaceRecognized event (map and robot set).
  topos::v1::NavigateEvent event;
};

class MapWriter {
 public:
  // Loads the memory of map `map_id` from `store`. DATA_LOSS for corrupt or
  // inconsistent records; the store's errors.
  static absl::StatusOr<std::unique_ptr<MapWriter>> Load(const std::string& map_id,
                                                         const PlaceMemoryOptions& options,
                                                         storage::MapStore* store,
                                                         ServerMetrics* metrics);

  // Recognise-or-learn `place` for `robot_id` in the context of the
  // session's previous place and path (SessionRecord.previous_place_id,
  // path_place_id), then commit
  // the records the decision changed (Decision::changed_places /
  // changed_nodes, and the memory header only when a place was learned),
  // `session` (the robot's session state after the frame that closed the
  // place, with previous_place_id and path_place_id set from the decision)
  // and the event in
  // one synced batch, with `new_frames` added to the map's frame count. On a
  // write error the memory is rebuilt from the store and the error
  // returned: UNAVAILABLE / RESOURCE_EXHAUSTED / DATA_LOSS. `thumbnail`
  // (null for none) is stored in the same batch when the place is learned,
  // and dropped when it is recognised.
  absl::StatusOr<CommittedDecision> ObserveAndCommit(
      const DetectedPlace& place, const std::string& robot_id, const SessionWrite& session,
      int64_t new_frames, const topos::v1::PlaceThumbnailRecord* thumbnail = nullptr);

  // Stores a session's state (and the map's frame count) in one batch.
  absl::Status CommitSession(const SessionWrite& session, int64_t new_frames, bool sync);

  // Makes the map active, moving or read-only (server/map_state.h) in one
  // synced write of its Map, and returns the Map. Once this returns, every
  // write above is refused with FAILED_PRECONDITION naming the map, so a
  // store snapshot taken after it (ExportMap) holds every write the map
  // will take. INVALID_ARGUMENT / FAILED_PRECONDITION from
  // CheckStateChange; the store's errors (the state is then unchanged).
  absl::StatusOr<topos::v1::Map> SetState(topos::v1::MapState state, const std::string& reason);
  // OK while the map takes writes, CheckTakesWrites' refusal otherwise.
  // Takes no lock while the map is active: robots call it for every frame.
  absl::Status CheckWritable() const;

  // The Map resource with current counts.
  topos::v1::Map map() const;
  // Query only.
  absl::StatusOr<Recognition> Recognize(const DetectedPlace& place) const;
  // NOT_FOUND for an unknown id. PLACE_VIEW_FULL reads the place's
  // thumbnail from the store (its errors), without holding the memory.
  absl::StatusOr<topos::v1::Place> GetPlace(uint64_t place_id, topos::v1::PlaceView view) const;
  // Up to `limit` places with id > after_id, in id order; thumbnails as
  // GetPlace.
  absl::StatusOr<std::vector<ListedPlace>> ListPlaces(uint64_t after_id, int limit,
                                                      topos::v1::PlaceView view) const;

 private:
  MapWriter(std::string map_id, PlaceMemoryOptions options, storage::MapStore* store,
            ServerMetrics* metrics);

  // Rebuilds the memory, header, counters and stats from the store.
  absl::Status ReloadLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Appends to `batch` the place, node and (when a place was learned,
  // `new_header`) header records that `decision` changed.
  absl::Status AddMemoryWritesLocked(const Decision& decision, int size_before,
                                     std::optional<topos::v1::MemoryState>* new_header,
                                     storage::MapWriteBatch* batch)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Writes `batch` with the map record refreshed; times it.
  absl::Status WriteLocked(storage::MapWriteBatch* batch, int64_t new_frames)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  PlaceStats StatsLocked(uint64_t place_id) const ABSL_SHARED_LOCKS_REQUIRED(mutex_);
  // Sets place.thumbnail_jpeg from the stored thumbnail, if there is one.
  absl::Status AddThumbnail(uint64_t place_id, topos::v1::Place* place) const;
  // broken_, then whether map_'s state takes writes.
  absl::Status WritableLocked() const ABSL_SHARED_LOCKS_REQUIRED(mutex_);

  const std::string map_id_;
  const PlaceMemoryOptions options_;
  storage::MapStore* const store_;
  ServerMetrics* const metrics_;

  mutable absl::Mutex mutex_;
  topos::v1::Map map_ ABSL_GUARDED_BY(mutex_);
  std::optional<PlaceMemory> memory_ ABSL_GUARDED_BY(mutex_);
  uint64_t next_event_id_ ABSL_GUARDED_BY(mutex_) = 1;
  // The stored memory header (MemoryState without places and nodes). Only
  // next_place_id changes after the first learn (the feature scale freezes
  // then), so a learn writes it without serialising the whole memory.
  topos::v1::MemoryState header_ ABSL_GUARDED_BY(mutex_);
  // Not OK once a failed write could not be undone in memory (the reload
  // from disk failed too): the memory may then hold a decision the disk does
  // not, so nothing more may be written.
  absl::Status broken_ ABSL_GUARDED_BY(mutex_);
  // Per place id, from the event log.
  std::map<uint64_t, PlaceStats> stats_ ABSL_GUARDED_BY(mutex_);
  // Whether map_'s state refuses writes; written under mutex_ whenever
  // map_ changes, read without it by CheckWritable.
  std::atomic<bool> refuses_writes_{false};
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_MAP_WRITER_H_
