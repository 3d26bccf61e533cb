#include "server/map_writer.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "base/stopwatch.h"
#include "server/map_records.h"
#include "server/map_state.h"
#include "server/navigate_events.h"
#include "server/resource_names.h"

namespace topos::server {

MapWriter::MapWriter(std::string map_id, PlaceMemoryOptions options, storage::MapStore* store,
                     ServerMetrics* metrics)
    : map_id_(std::move(map_id)), options_(std::move(options)), store_(store), metrics_(metrics) {}

absl::StatusOr<std::unique_ptr<MapWriter>> MapWriter::Load(const std::string& map_id,
                                                           const PlaceMemoryOptions& options,
                                                           storage::MapStore* store,
                                                           ServerMetrics* metrics) {
  auto writer = std::unique_ptr<MapWriter>(new MapWriter(map_id, options, store, metrics));
  absl::MutexLock lock(&writer->mutex_);
  TOPOS_RETURN_IF_ERROR(writer->ReloadLocked());
  return writer;
}

absl::Status MapWriter::ReloadLocked() {
  TOPOS_ASSIGN_OR_RETURN(map_, store_->GetMap(map_id_));
  refuses_writes_.store(!CheckTakesWrites(map_).ok());
  TOPOS_ASSIGN_OR_RETURN(std::optional<records::StoredMemory> stored,
                         records::ReadMemory(store_, map_id_));
  if (!stored.has_value()) {
    TOPOS_ASSIGN_OR_RETURN(PlaceMemory memory, PlaceMemory::Create(options_));
    memory_.emplace(std::move(memory));
    header_ = memory_->ToProto();  // empty: no places, no nodes
  } else {
    memory_.emplace(std::move(stored->memory));
    header_ = std::move(stored->header);
  }

  stats_.clear();
  next_event_id_ = 1;
  TOPOS_ASSIGN_OR_RETURN(std::vector<records::PlaceEventRecord> events,
                         records::ReadPlaceEvents(store_, map_id_));
  for (const records::PlaceEventRecord& event : events) {
    next_event_id_ = std::max(next_event_id_, event.event_id + 1);
    PlaceStats& stats = stats_[event.place_id];
    if (event.learned) {
      stats.learn_time = event.event_time;
    } else {
      ++stats.recognitions;
    }
  }
  return absl::OkStatus();
}

absl::Status MapWriter::WriteLocked(storage::MapWriteBatch* batch, int64_t new_frames) {
  topos::v1::Map updated = map_;
  updated.set_place_count(memory_->size());
  updated.set_frame_count(map_.frame_count() + new_frames);
  batch->map_id = map_id_;
  batch->map = updated;
  const Stopwatch stopwatch;
  absl::Status status = store_->Write(*batch);
  const double seconds = stopwatch.seconds();
  metrics_->ObserveDbWrite(seconds);
  metrics_->ObserveStage(Stage::kPersist, seconds);
  if (!status.ok()) {
    metrics_->CountDbWriteError();
    return status;
  }
  size_t bytes = batch->map_id.size() + updated.ByteSizeLong();
  for (const storage::RecordWrite& write : batch->writes) {
    bytes += write.key.size() + (write.value.has_value() ? write.value->size() : 0);
  }
  metrics_->CountDbWriteBytes(static_cast<double>(bytes));
  map_ = std::move(updated);
  return absl::OkStatus();
}

absl::Status MapWriter::AddMemoryWritesLocked(const Decision& decision, int size_before,
                                              std::optional<topos::v1::MemoryState>* new_header,
                                              storage::MapWriteBatch* batch) {
  for (uint64_t id : decision.changed_places) {
    TOPOS_ASSIGN_OR_RETURN(topos::v1::LearnedPlaceRecord record, memory_->PlaceRecord(id));
    batch->writes.push_back(records::PutPlace(id, record));
  }
  for (int key : decision.changed_nodes) {
    TOPOS_ASSIGN_OR_RETURN(topos::v1::TreeNodeRecord record, memory_->NodeRecord(key));
    batch->writes.push_back(records::PutTreeNode(key, record));
  }
  if (memory_->size() != size_before) {
    // The header (next id, frozen scale) only changes when a place is
    // learned. The scale freezes with the first place, so only then is the
    // header taken from the memory (of one place); after that only the next
    // id moves.
    if (size_before == 0) {
      *new_header = memory_->ToProto();
      (*new_header)->clear_places();
      (*new_header)->clear_nodes();
    } else {
      *new_header = header_;
      (*new_header)->set_next_place_id(static_cast<uint64_t>(memory_->size()) + 1);
    }
    batch->writes.push_back(records::PutMemoryHeader(**new_header));
  }
  return absl::OkStatus();
}

absl::StatusOr<CommittedDecision> MapWriter::ObserveAndCommit(
    const DetectedPlace& place, const std::string& robot_id, const SessionWrite& session,
    int64_t new_frames, const topos::v1::PlaceThumbnailRecord* thumbnail) {
  absl::MutexLock lock(&mutex_);
  TOPOS_RETURN_IF_ERROR(WritableLocked());
  const int size_before = memory_->size();
  const Stopwatch stopwatch;
  // The robot's previous place; one the memory no longer holds (a map
  // replaced by an import under a live session) is no context.
  ObserveContext context;
  const uint64_t previous = session.record.previous_place_id();
  if (previous <= static_cast<uint64_t>(memory_->size())) context.previous_place_id = previous;
  const uint64_t path = session.record.path_place_id();
  const uint64_t path_from = session.record.path_from_id();
  if (path <= static_cast<uint64_t>(memory_->size()) &&
      path_from <= static_cast<uint64_t>(memory_->size())) {
    context.path_place_id = path;
    context.path_from_id = path_from;
    context.path_length = session.record.path_length();
  }
  TOPOS_ASSIGN_OR_RETURN(Decision decision, memory_->Observe(place, robot_id, context));
  metrics_->ObserveStage(Stage::kMemory, stopwatch.seconds());

  CommittedDecision committed;
  committed.event = NewEvent(map_id_, robot_id);
  SetPlaceDecision(map_id_, decision, &committed.event);
  committed.event.set_decision_id(next_event_id_);
  committed.event.set_session(SessionName(map_id_, session.record.session_id()));
  const bool learned = decision.kind == DecisionKind::kLearned;

  storage::MapWriteBatch batch;
  std::optional<topos::v1::MemoryState> new_header;
  absl::Status build = AddMemoryWritesLocked(decision, size_before, &new_header, &batch);
  if (build.ok()) {
    batch.writes.insert(batch.writes.end(), session.frame_writes.begin(),
                        session.frame_writes.end());
    topos::v1::SessionRecord record = session.record;
    record.set_previous_place_id(decision.place_id);
    record.set_last_decision_id(next_event_id_);
    record.set_path_place_id(decision.path_place_id);
    record.set_path_from_id(decision.path_from_id);
    record.set_path_length(decision.path_length);
    batch.writes.push_back(records::PutSession(record));
    batch.writes.push_back(records::PutEvent(next_event_id_, committed.event));
    if (learned && thumbnail != nullptr) {
      batch.writes.push_back(records::PutThumbnail(decision.place_id, *thumbnail));
    }
  }
  batch.sync = true;
  absl::Status written = build.ok() ? WriteLocked(&batch, new_frames) : build;
  if (!written.ok()) {
    // The memory already holds the decision; put it back to what is stored.
    absl::Status reloaded = ReloadLocked();
    if (!reloaded.ok()) {
      broken_ = absl::UnavailableError(absl::StrCat(
          "map ", map_id_, " refuses writes until the server restarts: a failed write could not ",
          "be undone (", reloaded.message(), ")"));
      return broken_;
    }
    return written;
  }
  ++next_event_id_;
  if (new_header.has_value()) header_ = *std::move(new_header);
  if (learned) {
    stats_[decision.place_id].learn_time = committed.event.event_time();
    metrics_->CountPlaceLearned();
  } else {
    ++stats_[decision.place_id].recognitions;
  }
  metrics_->CountRecognition(!learned);
  committed.decision = std::move(decision);
  return committed;
}

absl::Status MapWriter::CommitSession(const SessionWrite& session, int64_t new_frames, bool sync) {
  absl::MutexLock lock(&mutex_);
  TOPOS_RETURN_IF_ERROR(WritableLocked());
  storage::MapWriteBatch batch;
  batch.sync = sync;
  batch.writes = session.frame_writes;
  batch.writes.push_back(records::PutSession(session.record));
  return WriteLocked(&batch, new_frames);
}

absl::StatusOr<topos::v1::Map> MapWriter::SetState(topos::v1::MapState state,
                                                   const std::string& reason) {
  absl::MutexLock lock(&mutex_);
  TOPOS_RETURN_IF_ERROR(broken_);
  TOPOS_RETURN_IF_ERROR(CheckStateChange(map_, state, reason));
  topos::v1::Map updated = map_;
  updated.set_state(state);
  updated.set_state_reason(state == topos::v1::MAP_STATE_ACTIVE ? "" : reason);
  storage::MapWriteBatch batch;
  batch.map_id = map_id_;
  batch.map = updated;
  batch.sync = true;
  const Stopwatch stopwatch;
  absl::Status status = store_->Write(batch);
  metrics_->ObserveDbWrite(stopwatch.seconds());
  if (!status.ok()) {
    metrics_->CountDbWriteError();
    return status;
  }
  metrics_->CountDbWriteBytes(static_cast<double>(map_id_.size() + updated.ByteSizeLong()));
  map_ = std::move(updated);
  refuses_writes_.store(!CheckTakesWrites(map_).ok());
  return map_;
}

absl::Status MapWriter::CheckWritable() const {
  if (!refuses_writes_.load()) return absl::OkStatus();
  absl::ReaderMutexLock lock(&mutex_);
  return CheckTakesWrites(map_);
}

absl::Status MapWriter::WritableLocked() const {
  TOPOS_RETURN_IF_ERROR(broken_);
  return CheckTakesWrites(map_);
}

topos::v1::Map MapWriter::map() const {
  absl::ReaderMutexLock lock(&mutex_);
  return map_;
}

absl::StatusOr<Recognition> MapWriter::Recognize(const DetectedPlace& place) const {
  absl::ReaderMutexLock lock(&mutex_);
  return memory_->Recognize(place);
}

PlaceStats MapWriter::StatsLocked(uint64_t place_id) const {
  auto it = stats_.find(place_id);
  return it == stats_.end() ? PlaceStats() : it->second;
}

absl::Status MapWriter::AddThumbnail(uint64_t place_id, topos::v1::Place* place) const {
  TOPOS_ASSIGN_OR_RETURN(std::optional<topos::v1::PlaceThumbnailRecord> thumbnail,
                         records::ReadThumbnail(store_, map_id_, place_id));
  if (thumbnail.has_value())
    *place->mutable_thumbnail_jpeg() = std::move(*thumbnail->mutable_jpeg());
  return absl::OkStatus();
}

absl::StatusOr<topos::v1::Place> MapWriter::GetPlace(uint64_t place_id,
                                                     topos::v1::PlaceView view) const {
  topos::v1::Place out;
  {
    absl::ReaderMutexLock lock(&mutex_);
    const LearnedPlace* place = memory_->place(place_id);
    if (place == nullptr) {
      return absl::NotFoundError(
          absl::StrCat("place ", PlaceName(map_id_, place_id), " not found"));
    }
    out = PlaceResource(map_id_, *place, StatsLocked(place_id), view);
  }
  if (view == topos::v1::PLACE_VIEW_FULL) TOPOS_RETURN_IF_ERROR(AddThumbnail(place_id, &out));
  return out;
}

absl::StatusOr<std::vector<ListedPlace>> MapWriter::ListPlaces(uint64_t after_id, int limit,
                                                               topos::v1::PlaceView view) const {
  std::vector<ListedPlace> out;
  {
    absl::ReaderMutexLock lock(&mutex_);
    std::vector<const LearnedPlace*> places;
    for (const LearnedPlace& place : memory_->places()) {
      if (place.id > after_id) places.push_back(&place);
    }
    std::sort(places.begin(), places.end(), [](auto* a, auto* b) { return a->id < b->id; });
    for (const LearnedPlace* place : places) {
      if (static_cast<int>(out.size()) >= limit) break;
      out.push_back({place->id, PlaceResource(map_id_, *place, StatsLocked(place->id), view)});
    }
  }
  if (view == topos::v1::PLACE_VIEW_FULL) {
    for (ListedPlace& listed : out) TOPOS_RETURN_IF_ERROR(AddThumbnail(listed.id, &listed.place));
  }
  return out;
}

}  // namespace topos::server
