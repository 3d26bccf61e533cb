#include "server/map_records.h"

#include <algorithm>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/status_macros.h"
#include "server/resource_names.h"

namespace topos::server::records {
namespace {

using storage::RecordWrite;
using storage::StoredRecord;
using topos::v1::RECORD_KIND_EVENT;
using topos::v1::RECORD_KIND_PLACE;
using topos::v1::RECORD_KIND_SESSION;
using topos::v1::RECORD_KIND_THUMBNAIL;
using topos::v1::RECORD_KIND_TREE;

constexpr char kHeaderKey[] = "header";
constexpr char kNodePrefix[] = "node/";
constexpr char kFrameInfix[] = "/frame/";

std::string Hex16(uint64_t id) { return absl::StrFormat("%016x", id); }

std::string SessionFramePrefix(const std::string& session_id) {
  return absl::StrCat(session_id, kFrameInfix);
}

template <typename Proto>
absl::StatusOr<Proto> Parse(const std::string& bytes, const std::string& what) {
  Proto proto;
  if (!proto.ParseFromString(bytes)) {
    return absl::DataLossError(absl::StrCat("stored ", what, " does not parse"));
  }
  return proto;
}

// Calls `f` on every record of `kind` after `after_key`, in key order, read
// kRecordPage at a time so a big map's raw bytes are never all held at once
// beside what they parse into. Pages are separate reads: callers hold the
// map's single writer (nothing else writes the map meanwhile).
constexpr int kRecordPage = 256;
template <typename F>
absl::Status ForEachRecordPage(storage::MapStore* store, const std::string& map_id,
                               topos::v1::RecordKind kind, std::string after_key, F f) {
  while (true) {
    TOPOS_ASSIGN_OR_RETURN(std::vector<StoredRecord> page,
                           store->ListRecords(map_id, kind, after_key, kRecordPage));
    for (const StoredRecord& record : page) TOPOS_RETURN_IF_ERROR(f(record));
    if (static_cast<int>(page.size()) < kRecordPage) return absl::OkStatus();
    after_key = page.back().key;
  }
}

}  // namespace

RecordWrite PutPlace(uint64_t place_id, const topos::v1::LearnedPlaceRecord& record) {
  return {RECORD_KIND_PLACE, Hex16(place_id), record.SerializeAsString()};
}

RecordWrite PutTreeNode(int node_key, const topos::v1::TreeNodeRecord& record) {
  return {RECORD_KIND_TREE, absl::StrFormat("%s%08x", kNodePrefix, node_key),
          record.SerializeAsString()};
}

RecordWrite PutMemoryHeader(const topos::v1::MemoryState& header) {
  return {RECORD_KIND_TREE, kHeaderKey, header.SerializeAsString()};
}

RecordWrite PutSession(const topos::v1::SessionRecord& record) {
  return {RECORD_KIND_SESSION, record.session_id(), record.SerializeAsString()};
}

RecordWrite PutSessionFrame(const std::string& session_id, const topos::v1::DetectorFrame& frame) {
  return {RECORD_KIND_SESSION, SessionFramePrefix(session_id) + Hex16(frame.frame_id()),
          frame.SerializeAsString()};
}

RecordWrite DeleteSessionFrame(const std::string& session_id, uint64_t frame_id) {
  return {RECORD_KIND_SESSION, SessionFramePrefix(session_id) + Hex16(frame_id), std::nullopt};
}

RecordWrite PutEvent(uint64_t event_id, const topos::v1::NavigateEvent& event) {
  return {RECORD_KIND_EVENT, Hex16(event_id), event.SerializeAsString()};
}

RecordWrite PutThumbnail(uint64_t place_id, const topos::v1::PlaceThumbnailRecord& record) {
  return {RECORD_KIND_THUMBNAIL, Hex16(place_id), record.SerializeAsString()};
}

absl::StatusOr<std::optional<topos::v1::PlaceThumbnailRecord>> ReadThumbnail(
    storage::MapStore* store, const std::string& map_id, uint64_t place_id) {
  const std::string key = Hex16(place_id);
  TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> value,
                         store->GetRecord(map_id, RECORD_KIND_THUMBNAIL, key));
  if (!value.has_value()) return std::optional<topos::v1::PlaceThumbnailRecord>();
  TOPOS_ASSIGN_OR_RETURN(
      topos::v1::PlaceThumbnailRecord record,
      Parse<topos::v1::PlaceThumbnailRecord>(*value, absl::StrCat("thumbnail ", key)));
  return std::optional<topos::v1::PlaceThumbnailRecord>(std::move(record));
}

absl::StatusOr<std::optional<StoredMemory>> ReadMemory(storage::MapStore* store,
                                                      const std::string& map_id) {
  TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> header_bytes,
                         store->GetRecord(map_id, RECORD_KIND_TREE, kHeaderKey));
  if (!header_bytes.has_value()) return std::optional<StoredMemory>();
  TOPOS_ASSIGN_OR_RETURN(topos::v1::MemoryState header,
                         Parse<topos::v1::MemoryState>(*header_bytes, "memory header"));
  header.clear_places();
  header.clear_nodes();
  auto inconsistent = [&map_id](const absl::Status& s) {
    return absl::DataLossError(
        absl::StrCat("stored memory of map ", map_id, " is inconsistent: ", s.message()));
  };
  absl::StatusOr<PlaceMemory::Restorer> restorer = PlaceMemory::Restorer::Begin(header);
  if (!restorer.ok()) return inconsistent(restorer.status());
  // One record is parsed at a time into a reused message; a restore error
  // is the memory's, a parse error the record's.
  topos::v1::LearnedPlaceRecord place;
  absl::Status restore_error;
  TOPOS_RETURN_IF_ERROR(ForEachRecordPage(
      store, map_id, RECORD_KIND_PLACE, "", [&](const StoredRecord& record) {
        if (!place.ParseFromString(record.value)) {
          return absl::DataLossError(absl::StrCat("stored place ", record.key, " does not parse"));
        }
        restore_error = restorer->AddPlace(place);
        return restore_error.ok() ? absl::OkStatus() : inconsistent(restore_error);
      }));
  topos::v1::TreeNodeRecord node;
  // "header" sorts before "node/", so listing after the prefix skips it.
  TOPOS_RETURN_IF_ERROR(ForEachRecordPage(
      store, map_id, RECORD_KIND_TREE, kNodePrefix, [&](const StoredRecord& record) {
        if (record.key.rfind(kNodePrefix, 0) != 0) return absl::OkStatus();
        if (!node.ParseFromString(record.value)) {
          return absl::DataLossError(absl::StrCat("stored tree ", record.key, " does not parse"));
        }
        restore_error = restorer->AddNode(node);
        return restore_error.ok() ? absl::OkStatus() : inconsistent(restore_error);
      }));
  absl::StatusOr<PlaceMemory> memory = std::move(*restorer).Finish();
  if (!memory.ok()) return inconsistent(memory.status());
  return std::optional<StoredMemory>(StoredMemory{std::move(header), *std::move(memory)});
}

absl::StatusOr<std::vector<PlaceEventRecord>> ReadPlaceEvents(storage::MapStore* store,
                                                              const std::string& map_id) {
  TOPOS_ASSIGN_OR_RETURN(std::vector<StoredRecord> stored,
                         store->ListRecords(map_id, RECORD_KIND_EVENT, "", 0));
  std::vector<PlaceEventRecord> events;
  for (const StoredRecord& record : stored) {
    TOPOS_ASSIGN_OR_RETURN(topos::v1::NavigateEvent event,
                           Parse<topos::v1::NavigateEvent>(record.value, "event " + record.key));
    PlaceEventRecord out;
    if (!absl::SimpleHexAtoi(record.key, &out.event_id)) out.event_id = 0;
    out.learned = event.has_place_learned();
    const std::string& place =
        out.learned ? event.place_learned().place() : event.place_recognized().place();
    // The event names its place as the client saw it; the id is the number.
    absl::StatusOr<PlaceRef> name = ParsePlaceName(place, "place");
    if (!name.ok()) continue;
    out.place_id = name->place_id;
    out.event_time = event.event_time();
    events.push_back(std::move(out));
  }
  return events;
}

absl::StatusOr<std::vector<topos::v1::NavigateEvent>> ReadSessionDecisions(
    storage::MapStore* store, const std::string& map_id, const std::string& session,
    uint64_t after_id, uint64_t upto_id) {
  std::vector<topos::v1::NavigateEvent> decisions;
  // Event ids are dense (one per decision of the map), so the range is
  // this many keys; a client further behind gets the newest of them.
  after_id = std::max(after_id, upto_id > kMaxReplayedEvents ? upto_id - kMaxReplayedEvents : 0);
  if (upto_id <= after_id) return decisions;
  TOPOS_ASSIGN_OR_RETURN(std::vector<StoredRecord> stored,
                         store->ListRecords(map_id, RECORD_KIND_EVENT, Hex16(after_id),
                                            static_cast<int>(upto_id - after_id)));
  for (const StoredRecord& record : stored) {
    uint64_t id = 0;
    if (!absl::SimpleHexAtoi(record.key, &id) || id <= after_id) continue;
    if (id > upto_id) break;
    TOPOS_ASSIGN_OR_RETURN(topos::v1::NavigateEvent event,
                           Parse<topos::v1::NavigateEvent>(record.value, "event " + record.key));
    if (event.session() != session) continue;
    event.set_decision_id(id);
    decisions.push_back(std::move(event));
  }
  return decisions;
}

absl::StatusOr<std::optional<topos::v1::SessionRecord>> ReadSession(storage::MapStore* store,
                                                                    const std::string& map_id,
                                                                    const std::string& session_id) {
  TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> bytes,
                         store->GetRecord(map_id, RECORD_KIND_SESSION, session_id));
  if (!bytes.has_value()) return std::optional<topos::v1::SessionRecord>();
  TOPOS_ASSIGN_OR_RETURN(topos::v1::SessionRecord record,
                         Parse<topos::v1::SessionRecord>(*bytes, "session " + session_id));
  return std::optional<topos::v1::SessionRecord>(std::move(record));
}

absl::StatusOr<std::map<uint64_t, topos::v1::DetectorFrame>> ReadSessionFrames(
    storage::MapStore* store, const std::string& map_id, const std::string& session_id) {
  constexpr int kPage = 256;
  const std::string prefix = SessionFramePrefix(session_id);
  std::map<uint64_t, topos::v1::DetectorFrame> frames;
  std::string after = prefix;
  while (true) {
    TOPOS_ASSIGN_OR_RETURN(std::vector<StoredRecord> page,
                           store->ListRecords(map_id, RECORD_KIND_SESSION, after, kPage));
    for (StoredRecord& record : page) {
      if (record.key.rfind(prefix, 0) != 0) return frames;  // past the session's frames
      uint64_t id = 0;
      topos::v1::DetectorFrame frame;
      if (!absl::SimpleHexAtoi(record.key.substr(prefix.size()), &id) ||
          !frame.ParseFromString(record.value) || frame.frame_id() != id) {
        return absl::DataLossError(absl::StrCat("stored frame record '", record.key,
                                                "' of session ", session_id,
                                                " is not a frame of that session"));
      }
      frames.emplace(id, std::move(frame));
      after = std::move(record.key);
    }
    if (static_cast<int>(page.size()) < kPage) return frames;
  }
}

absl::Status RetargetArchiveEvents(const std::string& map_id, topos::v1::MapArchive* archive) {
  for (topos::v1::MapRecord& record : *archive->mutable_records()) {
    if (record.kind() != RECORD_KIND_EVENT) continue;
    TOPOS_ASSIGN_OR_RETURN(
        topos::v1::NavigateEvent event,
        Parse<topos::v1::NavigateEvent>(record.value(), "event " + record.key()));
    std::string* place = event.has_place_learned()
                             ? event.mutable_place_learned()->mutable_place()
                             : event.mutable_place_recognized()->mutable_place();
    absl::StatusOr<PlaceRef> name = ParsePlaceName(*place, "place");
    if (!name.ok()) {
      return absl::DataLossError(
          absl::StrCat("archived event ", record.key(), " names no place: '", *place, "'"));
    }
    *place = PlaceName(map_id, name->place_id);
    event.set_map(MapName(map_id));
    if (const size_t at = event.session().rfind("/sessions/"); at != std::string::npos) {
      event.set_session(SessionName(map_id, event.session().substr(at + 10)));
    }
    record.set_value(event.SerializeAsString());
  }
  return absl::OkStatus();
}

}  // namespace topos::server::records
