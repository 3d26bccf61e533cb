// The schema of a map's records: every RecordKind the server stores, its key
// layout and its value type, with the typed writes and reads of them. This
// is the one file that knows how a map is laid out in the store
// (storage/map_store.h keeps records as opaque bytes, keyed per map).
//
//   kind      key                                      value
//   PLACE     16 hex digits of the place id            topos.v1.LearnedPlaceRecord
//   TREE      "header"                                 topos.v1.MemoryState without
//                                                      places and nodes
//   TREE      "node/" + 8 hex digits of the node key   topos.v1.TreeNodeRecord
//   SESSION   session id                               topos.v1.SessionRecord
//   SESSION   session id + "/frame/" + 16 hex digits   topos.v1.DetectorFrame
//             of the frame id                          (server/session_frames.h)
//   EVENT     16 hex digits of a per-map counter       topos.v1.NavigateEvent (place
//                                                      learned or recognised)
//   THUMBNAIL 16 hex digits of the place id            topos.v1.PlaceThumbnailRecord
//                                                      (written once, with the place)
//
// Hex digits are lower case and fixed width, so key order is id order. The
// Map resource itself is the store's (MapStore::GetMap, MapWriteBatch::map).
// A place's subplaces live inside its place record; kind 2 (subplaces) is
// retired.
//
// Pure functions and value types; thread-safe (the reads are the store's).
#ifndef TOPOS_SERVER_MAP_RECORDS_H_
#define TOPOS_SERVER_MAP_RECORDS_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "google/protobuf/timestamp.pb.h"
#include "core/place_memory.h"
#include "storage/map_store.h"
#include "topos/v1/detector_state.pb.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/memory_state.pb.h"
#include "topos/v1/navigate.pb.h"
#include "topos/v1/session.pb.h"

namespace topos::server::records {

// ---- Writes (one RecordWrite each, for a MapWriteBatch) ----------------------

storage::RecordWrite PutPlace(uint64_t place_id, const topos::v1::LearnedPlaceRecord& record);
storage::RecordWrite PutTreeNode(int node_key, const topos::v1::TreeNodeRecord& record);
// `header`: a MemoryState whose places and nodes are empty.
storage::RecordWrite PutMemoryHeader(const topos::v1::MemoryState& header);
storage::RecordWrite PutSession(const topos::v1::SessionRecord& record);
storage::RecordWrite PutSessionFrame(const std::string& session_id,
                                     const topos::v1::DetectorFrame& frame);
storage::RecordWrite DeleteSessionFrame(const std::string& session_id, uint64_t frame_id);
storage::RecordWrite PutEvent(uint64_t event_id, const topos::v1::NavigateEvent& event);
storage::RecordWrite PutThumbnail(uint64_t place_id, const topos::v1::PlaceThumbnailRecord& record);

// ---- Reads (DATA_LOSS naming the record when one does not parse) -------------

// A map's stored memory: the memory, and its header record (the
// MemoryState without places and nodes).
struct StoredMemory {
  topos::v1::MemoryState header;
  PlaceMemory memory;
};

// The stored memory of map `map_id`, restored a record at a time
// (PlaceMemory::Restorer: a map of 10^5 places is never held parsed whole,
// BENCHMARKS.md "Cold start"), or nullopt for a map that never learned a
// place (no header). DATA_LOSS naming the record that does not parse, or
// "stored memory of map M is inconsistent: ..." with the restore's error.
// Reads the records a page at a time: call it as the map's single writer.
absl::StatusOr<std::optional<StoredMemory>> ReadMemory(storage::MapStore* store,
                                                      const std::string& map_id);

// A stored place event, as much of it as a reload needs.
struct PlaceEventRecord {
  uint64_t event_id = 0;  // 0 when the key is not hex (never written so)
  uint64_t place_id = 0;
  bool learned = false;  // PlaceLearned; otherwise PlaceRecognized
  google::protobuf::Timestamp event_time;
};

// The place events of map `map_id`, in event order. An event whose place is
// not a place name (maps/{map}/places/{id}) is left out.
absl::StatusOr<std::vector<PlaceEventRecord>> ReadPlaceEvents(storage::MapStore* store,
                                                              const std::string& map_id);

// The stored decisions (PlaceLearned / PlaceRecognized events) of session
// `session` (its name) with after_id < decision_id <= upto_id, in order,
// decision_id set from the key, among the map's last kMaxReplayedEvents
// events up to upto_id (so it reads at most that many records).
inline constexpr uint64_t kMaxReplayedEvents = 4096;
absl::StatusOr<std::vector<topos::v1::NavigateEvent>> ReadSessionDecisions(
    storage::MapStore* store, const std::string& map_id, const std::string& session,
    uint64_t after_id, uint64_t upto_id);

// The thumbnail of place `place_id` of map `map_id`, if stored (places
// learned without images, or before thumbnails existed, have none).
absl::StatusOr<std::optional<topos::v1::PlaceThumbnailRecord>> ReadThumbnail(
    storage::MapStore* store, const std::string& map_id, uint64_t place_id);

// Session `session_id` of map `map_id`, if stored.
absl::StatusOr<std::optional<topos::v1::SessionRecord>> ReadSession(storage::MapStore* store,
                                                                    const std::string& map_id,
                                                                    const std::string& session_id);

// The stored frame records of session `session_id`, by frame id. DATA_LOSS
// naming the record when one is not a frame of that session.
absl::StatusOr<std::map<uint64_t, topos::v1::DetectorFrame>> ReadSessionFrames(
    storage::MapStore* store, const std::string& map_id, const std::string& session_id);

// ---- Archives -----------------------------------------------------------------

// Points the events of an archive at map `map_id` (ImportMap under an id
// other than the exported one): each event's map and place names, which
// name the map they were written in. DATA_LOSS naming the record when an
// event does not parse or names no place.
absl::Status RetargetArchiveEvents(const std::string& map_id, topos::v1::MapArchive* archive);

}  // namespace topos::server::records

#endif  // TOPOS_SERVER_MAP_RECORDS_H_
