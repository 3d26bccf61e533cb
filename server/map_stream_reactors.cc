#include "server/map_stream_reactors.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "base/field_status.h"
#include "base/status_macros.h"
#include "core/map_config.h"
#include "server/map_records.h"
#include "server/map_state.h"
#include "server/resource_names.h"
#include "server/routing_header.h"
#include "storage/crc32c.h"

namespace topos::server {
namespace {

grpc::Status Unavailable() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down");
}

grpc::Status TooManyStreams(const ServiceEnv& env) {
  return grpc::Status(
      grpc::StatusCode::RESOURCE_EXHAUSTED,
      absl::StrCat("the server has its maximum of ", env.limits.max_streams, " streams open"));
}

// Admission shared by the three reactors: empty status = admitted. The
// caller must authenticate before it takes a stream slot; what it may do on
// which map is decided once the map is known.
std::optional<grpc::Status> Admit(ServiceEnv* env, const grpc::CallbackServerContext& context,
                                  CallerCredentials* credentials, bool* holds_slot) {
  if (env->draining.load()) return Unavailable();
  *credentials = CredentialsOf(context);
  if (absl::StatusOr<Caller> caller = env->access->Authenticate(*credentials); !caller.ok()) {
    return ToGrpcStatus(caller.status());
  }
  if (!env->slots.AcquireStream()) return TooManyStreams(*env);
  *holds_slot = true;
  env->metrics->active_streams().Increment();
  return std::nullopt;
}

void Release(ServiceEnv* env, bool holds_slot) {
  if (!holds_slot) return;
  env->slots.ReleaseStream();
  env->metrics->active_streams().Decrement();
}

}  // namespace

// ---- WatchMap ---------------------------------------------------------------

WatchMapReactor::WatchMapReactor(ServiceEnv* env, grpc::CallbackServerContext* context,
                                 const topos::v1::WatchMapRequest* request)
    : env_(env) {
  if (std::optional<grpc::Status> refused =
          Admit(env_, *context, &credentials_, &holds_stream_slot_)) {
    EndWith(*refused);
    return;
  }
  {
    absl::MutexLock lock(&mutex_);
    setup_pending_ = true;
  }
  env_->pool->Submit([this, name = request->map(), frames = request->include_frame_results(),
                      routing = RoutingHeaderValues(*context)] {
    Register(name, frames, routing);
  });
}

void WatchMapReactor::Run(ReactorActions actions) {
  if (actions.start_write) StartWrite(&write_buffer_);
  // Last: Finish may run OnDone, which deletes this.
  if (actions.finish.has_value()) Finish(rpc_timer_.Record(*actions.finish));
}

void WatchMapReactor::Register(std::string map_name, bool include_frame_results,
                               const std::vector<std::string>& routing) {
  absl::StatusOr<std::string> map_id = ParseMapName(map_name, "map");
  if (map_id.ok()) {
    if (absl::Status agrees = CheckRoutingHeader(routing, *map_id); !agrees.ok()) map_id = agrees;
  }
  // Allowed before the map is looked up (nothing said of whether it
  // exists), and registered so a credentials reload that withdraws read
  // ends the watch. OnDone drops the registration.
  absl::Status allowed = map_id.status();
  if (allowed.ok()) {
    absl::StatusOr<std::unique_ptr<AccessControl::Registration>> standing =
        env_->access->Register(credentials_, *map_id, Role::ROLE_READ,
                               [this](absl::Status why) { EndWith(ToGrpcStatus(why)); });
    allowed = standing.status();
    if (standing.ok()) standing_ = *std::move(standing);
  }
  absl::StatusOr<std::shared_ptr<MapRuntime>> runtime =
      allowed.ok() ? env_->registry->Get(*map_id)
                   : absl::StatusOr<std::shared_ptr<MapRuntime>>(allowed);
  absl::StatusOr<int> watcher_id = absl::UnknownError("not registered");
  if (!runtime.ok()) {
    watcher_id = runtime.status();
  } else {
    MapWatcher watcher;
    watcher.include_frame_results = include_frame_results;
    watcher.on_event = [this](const topos::v1::NavigateEvent& event) { Enqueue(event); };
    watcher.on_end = [this](const absl::Status& why) { EndFromMap(why); };
    watcher_id = (*runtime)->watchers().Add(std::move(watcher));
  }
  ReactorActions actions;
  bool remove = false;
  bool live = false;
  {
    absl::MutexLock lock(&mutex_);
    if (!watcher_id.ok()) {
      setup_pending_ = false;
      ended_ = true;
      end_status_ = ToGrpcStatus(watcher_id.status());
      FinishLocked(&actions);
    } else if (ended_) {
      // Cancelled while registering, or the map ended the watch already
      // (then on_end ran and the id is gone; removing it is a no-op).
      setup_pending_ = false;
      remove = true;
    } else {
      // setup_pending_ stays set until the metadata is sent, so nothing
      // finishes the call before that.
      runtime_ = *runtime;
      watcher_id_ = *watcher_id;
      live = true;
    }
  }
  if (remove) {
    (*runtime)->watchers().Remove(*watcher_id);
    absl::MutexLock lock(&mutex_);
    watcher_id_ = 0;
    FinishLocked(&actions);
  }
  if (live) {
    // Initial metadata tells the client the watch is registered: every
    // event published from now on reaches it. Sent before any write (Enqueue
    // only queues until `registered_`), so it is never sent twice.
    StartSendInitialMetadata();
    absl::MutexLock lock(&mutex_);
    setup_pending_ = false;
    registered_ = true;
    WriteLocked(&actions);
    FinishLocked(&actions);
  }
  Run(std::move(actions));
}

void WatchMapReactor::Enqueue(const topos::v1::NavigateEvent& event) {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    if (ended_) return;
    if (queue_.size() >= kMaxQueuedEvents) {
      queue_.pop_front();
      env_->metrics->CountBackpressure();
    }
    queue_.push_back(event);
    WriteLocked(&actions);
  }
  Run(std::move(actions));
}

void WatchMapReactor::EndFromMap(const absl::Status& why) {
  // Called by the runtime, under its watcher lock; the watcher is already
  // forgotten there, so nothing is left to remove.
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    if (!ended_) {
      ended_ = true;
      end_status_ = ToGrpcStatus(why);
    }
    queue_.clear();
    watcher_id_ = 0;
    FinishLocked(&actions);
  }
  Run(std::move(actions));
}

void WatchMapReactor::WriteLocked(ReactorActions* actions) {
  if (!registered_ || write_in_flight_ || ended_ || queue_.empty()) return;
  write_buffer_ = std::move(queue_.front());
  queue_.pop_front();
  write_in_flight_ = true;
  actions->start_write = true;
}

void WatchMapReactor::FinishLocked(ReactorActions* actions) {
  if (finish_called_ || !ended_ || setup_pending_ || write_in_flight_ || watcher_id_ != 0) return;
  finish_called_ = true;
  actions->finish = end_status_;
}

void WatchMapReactor::OnWriteDone(bool ok) {
  const grpc::Status client_gone(grpc::StatusCode::CANCELLED, "the client went away");
  ReactorActions actions;
  bool end = false;
  {
    absl::MutexLock lock(&mutex_);
    write_in_flight_ = false;
    if (!ok && !ended_) {
      // Ended here already, so no Enqueue starts a write before EndWith.
      end = true;
      ended_ = true;
      end_status_ = client_gone;
    } else if (ok) {
      WriteLocked(&actions);
    }
    // Already ended (OnCancel ran while this write was in flight): OnCancel
    // could not finish then, so this is the last chance to.
    if (ended_ && !end) FinishLocked(&actions);
  }
  if (end) {
    EndWith(client_gone);  // nothing to start or finish in `actions`
    return;
  }
  Run(std::move(actions));
}

void WatchMapReactor::OnCancel() {
  EndWith(grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled"));
}

void WatchMapReactor::EndWith(const grpc::Status& status) {
  std::shared_ptr<MapRuntime> runtime;
  int watcher_id = 0;
  {
    absl::MutexLock lock(&mutex_);
    if (!ended_) end_status_ = status;
    ended_ = true;
    runtime = runtime_;
    watcher_id = watcher_id_;
  }
  // Outside mutex_: Publish holds the watcher lock while calling Enqueue,
  // which takes mutex_.
  if (watcher_id != 0) runtime->watchers().Remove(watcher_id);
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    watcher_id_ = 0;
    FinishLocked(&actions);
  }
  Run(std::move(actions));
}

void WatchMapReactor::OnDone() {
  rpc_timer_.Observe(env_->metrics);
  Release(env_, holds_stream_slot_);
  delete this;
}

// ---- ExportMap --------------------------------------------------------------

ExportMapReactor::ExportMapReactor(ServiceEnv* env, grpc::CallbackServerContext* context,
                                   const topos::v1::ExportMapRequest* request)
    : env_(env) {
  if (std::optional<grpc::Status> refused =
          Admit(env_, *context, &credentials_, &holds_stream_slot_)) {
    ReactorActions actions;
    {
      absl::MutexLock lock(&mutex_);
      preparing_ = false;
      error_ = *refused;
      NextLocked(&actions);
    }
    Run(std::move(actions));
    return;
  }
  env_->pool->Submit([this, name = request->name(), routing = RoutingHeaderValues(*context)] {
    Prepare(name, routing);
  });
}

void ExportMapReactor::Run(ReactorActions actions) {
  if (actions.start_write) StartWrite(&write_buffer_);
  // Last: Finish may run OnDone, which deletes this.
  if (actions.finish.has_value()) Finish(rpc_timer_.Record(*actions.finish));
}

void ExportMapReactor::Prepare(std::string map_name, const std::vector<std::string>& routing) {
  std::vector<topos::v1::MapArchiveChunk> chunks;
  absl::Status status = [&]() -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(std::string map_id, ParseMapName(map_name, "name"));
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(routing, map_id));
    TOPOS_RETURN_IF_ERROR(env_->access->Decide(credentials_, map_id, Role::ROLE_READ));
    TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<MapRuntime> runtime, env_->registry->Get(map_id));
    TOPOS_ASSIGN_OR_RETURN(topos::v1::MapArchive archive, runtime->Export());
    const std::string bytes = archive.SerializeAsString();
    topos::v1::MapArchiveChunk header;
    *header.mutable_header()->mutable_map() = archive.map();
    header.mutable_header()->set_format_version(1);
    chunks.push_back(std::move(header));
    // A 1 MiB chunk plus its framing would not fit a 1 MiB message limit.
    const size_t limit = static_cast<size_t>(std::max(env_->limits.max_message_bytes, 2048));
    const size_t chunk_bytes = std::min(kChunkBytes, limit - kChunkFramingBytes);
    for (size_t offset = 0; offset < bytes.size(); offset += chunk_bytes) {
      topos::v1::MapArchiveChunk data;
      data.set_data(bytes.substr(offset, chunk_bytes));
      chunks.push_back(std::move(data));
    }
    topos::v1::MapArchiveChunk trailer;
    trailer.mutable_trailer()->set_total_bytes(bytes.size());
    trailer.mutable_trailer()->set_crc32c(storage::Crc32c(bytes));
    chunks.push_back(std::move(trailer));
    return absl::OkStatus();
  }();
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    preparing_ = false;
    if (!status.ok()) error_ = ToGrpcStatus(status);
    chunks_ = std::move(chunks);
    NextLocked(&actions);
  }
  Run(std::move(actions));
}

void ExportMapReactor::NextLocked(ReactorActions* actions) {
  if (finish_called_ || preparing_ || write_in_flight_) return;
  if (!error_.has_value() && cancelled_) {
    error_ = grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled");
  }
  if (!error_.has_value() && next_chunk_ < chunks_.size()) {
    write_buffer_ = std::move(chunks_[next_chunk_++]);
    write_in_flight_ = true;
    actions->start_write = true;
    return;
  }
  finish_called_ = true;
  actions->finish = error_.value_or(grpc::Status::OK);
}

void ExportMapReactor::OnWriteDone(bool ok) {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    write_in_flight_ = false;
    if (!ok && !error_.has_value()) {
      error_ = grpc::Status(grpc::StatusCode::CANCELLED, "the client went away");
    }
    NextLocked(&actions);
  }
  Run(std::move(actions));
}

void ExportMapReactor::OnCancel() {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    cancelled_ = true;
    NextLocked(&actions);
  }
  Run(std::move(actions));
}

void ExportMapReactor::OnDone() {
  rpc_timer_.Observe(env_->metrics);
  Release(env_, holds_stream_slot_);
  delete this;
}

// ---- ImportMap --------------------------------------------------------------

ImportMapReactor::ImportMapReactor(ServiceEnv* env, grpc::CallbackServerContext* context,
                                   topos::v1::Map* response)
    : env_(env), context_(context), response_(response) {
  if (std::optional<grpc::Status> refused =
          Admit(env_, *context, &credentials_, &holds_stream_slot_)) {
    End(*std::move(refused));
    return;
  }
  StartRead(&read_buffer_);
}

void ImportMapReactor::Run(ReactorActions actions) {
  // Reads are started by OnReadDone itself (one at a time; no shared state).
  if (actions.finish.has_value()) Finish(rpc_timer_.Record(*actions.finish));
}

void ImportMapReactor::FinishLocked(grpc::Status status, ReactorActions* actions) {
  if (finish_called_) return;
  finish_called_ = true;
  actions->finish = std::move(status);
}

void ImportMapReactor::End(grpc::Status status) {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    FinishLocked(std::move(status), &actions);
  }
  Run(std::move(actions));
}

absl::Status ImportMapReactor::Accept(const topos::v1::ImportMapRequest& request) {
  switch (expect_) {
    case Expect::kTarget:
      if (!request.has_target()) return InvalidField("target", "the first message must carry it");
      if (!IsValidMapId(request.target().map_id())) {
        return InvalidField("target.map_id", "must match [a-z][a-z0-9-]{0,62}");
      }
      TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context_, request.target().map_id()));
      TOPOS_RETURN_IF_ERROR(
          env_->access->Decide(credentials_, request.target().map_id(), Role::ROLE_ADMIN));
      map_id_ = request.target().map_id();
      expect_ = Expect::kHeader;
      return absl::OkStatus();
    case Expect::kHeader:
      if (!request.chunk().has_header()) {
        return InvalidField("chunk.header", "the second message must carry the archive header");
      }
      if (request.chunk().header().format_version() != 1) {
        return InvalidField("chunk.header.format_version", "only format 1 is supported");
      }
      expect_ = Expect::kData;
      return absl::OkStatus();
    case Expect::kData:
      if (request.chunk().has_trailer()) {
        trailer_ = request.chunk().trailer();
        expect_ = Expect::kEnd;
        return absl::OkStatus();
      }
      if (!request.has_chunk() ||
          request.chunk().chunk_case() != topos::v1::MapArchiveChunk::kData) {
        return InvalidField("chunk.data", "expected a data chunk or the trailer");
      }
      if (static_cast<int64_t>(data_.size() + request.chunk().data().size()) >
          env_->limits.max_archive_bytes) {
        return FieldError(
            absl::StatusCode::kResourceExhausted, "chunk.data",
            absl::StrCat("the archive exceeds ", env_->limits.max_archive_bytes, " bytes"));
      }
      if (!env_->import_bytes.TryReserve(request.chunk().data().size())) {
        return FieldError(absl::StatusCode::kResourceExhausted, "chunk.data",
                          absl::StrCat("the imports in flight hold ", env_->import_bytes.held(),
                                       " bytes of max_import_bytes_in_flight ",
                                       env_->import_bytes.limit(), "; retry when one has ended"));
      }
      reserved_bytes_ += request.chunk().data().size();
      env_->metrics->import_buffered_bytes().Increment(request.chunk().data().size());
      crc_ = storage::Crc32cExtend(crc_, request.chunk().data());
      data_.append(request.chunk().data());
      return absl::OkStatus();
    case Expect::kEnd:
      return InvalidField("chunk", "nothing may follow the trailer");
  }
  return absl::InternalError("unreachable");
}

absl::Status ImportMapReactor::Commit() {
  if (trailer_.total_bytes() != data_.size()) {
    return InvalidField(
        "chunk.trailer.total_bytes",
        absl::StrCat("says ", trailer_.total_bytes(), " bytes; ", data_.size(), " arrived"));
  }
  if (trailer_.crc32c() != crc_) {
    return FieldError(absl::StatusCode::kDataLoss, "chunk.trailer.crc32c",
                      "does not match the data received");
  }
  topos::v1::MapArchive archive;
  const bool parsed = archive.ParseFromString(data_);
  // The parsed archive is the copy from here on: two copies of a large
  // archive at once is what the budget's comment allows, not three.
  std::string().swap(data_);
  if (!parsed) {
    return FieldError(absl::StatusCode::kDataLoss, "chunk.data", "the archive does not parse");
  }
  // The archive must be usable by this build before anything is stored.
  TOPOS_RETURN_IF_ERROR(MapPipelineOf(archive.map()).status());
  // Its events name the exported map; they must name this one.
  TOPOS_RETURN_IF_ERROR(records::RetargetArchiveEvents(map_id_, &archive));
  // The state is the exporting server's (a map exported for a move is
  // moving there); here the map starts active.
  archive.mutable_map()->set_state(topos::v1::MAP_STATE_ACTIVE);
  archive.mutable_map()->clear_state_reason();
  // Over a map that takes no writes, say so rather than ALREADY_EXISTS.
  if (absl::StatusOr<topos::v1::Map> existing = env_->registry->store().GetMap(map_id_);
      existing.ok()) {
    TOPOS_RETURN_IF_ERROR(CheckTakesWrites(*existing));
  }
  TOPOS_RETURN_IF_ERROR(env_->registry->store().ImportMap(map_id_, MapName(map_id_), archive));
  absl::StatusOr<std::shared_ptr<MapRuntime>> runtime = env_->registry->Get(map_id_);
  if (!runtime.ok()) {
    // Inconsistent records: take the map back out.
    env_->registry->Evict(map_id_);
    env_->registry->Delete(map_id_).IgnoreError();
    return absl::DataLossError(absl::StrCat("the archive's records do not form a valid map: ",
                                            runtime.status().message()));
  }
  *response_ = (*runtime)->writer().map();
  return absl::OkStatus();
}

void ImportMapReactor::OnReadDone(bool ok) {
  if (ok) {
    absl::Status accepted = Accept(read_buffer_);
    if (accepted.ok()) {
      StartRead(&read_buffer_);
      return;
    }
    End(ToGrpcStatus(accepted));
    return;
  }
  // The client half-closed (or the call was cancelled).
  if (expect_ != Expect::kEnd) {
    End(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                     "chunk.trailer: the stream ended before the archive trailer"));
    return;
  }
  env_->pool->Submit([this] {
    // A client that gave up must not find the map created behind its back.
    absl::Status status =
        context_->IsCancelled() ? absl::CancelledError("the import was cancelled") : Commit();
    End(ToGrpcStatus(status));
  });
}

void ImportMapReactor::OnCancel() {
  // The pending read completes with ok = false and finishes the call, or
  // the commit task does.
}

void ImportMapReactor::OnDone() {
  rpc_timer_.Observe(env_->metrics);
  env_->import_bytes.Release(reserved_bytes_);
  env_->metrics->import_buffered_bytes().Decrement(reserved_bytes_);
  Release(env_, holds_stream_slot_);
  delete this;
}

}  // namespace topos::server
