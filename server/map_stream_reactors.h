// The map-level streaming RPCs: WatchMap, ExportMap and ImportMap.
//
// Each is a callback reactor that owns its state, keeps at most one read or
// write in flight, does its blocking work (map loading, RocksDB snapshots,
// imports) on the WorkerPool, and deletes itself in OnDone. Thread-safe as
// gRPC requires: reactions and worker tasks synchronise on the reactor's
// mutex and decide as server/reactor_actions.h says, so Finish is called
// exactly once, when nothing else can touch the reactor any more.
#ifndef TOPOS_SERVER_MAP_STREAM_REACTORS_H_
#define TOPOS_SERVER_MAP_STREAM_REACTORS_H_

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "grpcpp/grpcpp.h"
#include "server/reactor_actions.h"
#include "server/rpc_timer.h"
#include "server/service_env.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::server {

// Streams every place event (detected, learned, recognised) published on a
// map from the moment it is registered, and with include_frame_results also
// every robot's FrameResult and FrameError. The server sends the initial
// metadata once the watch is registered, so a client that waits for it
// knows no later event is missed. A watcher that cannot keep up loses its
// oldest events beyond kMaxQueuedEvents (counted as back-pressure) rather
// than slowing the robots down. The watch ends with NOT_FOUND (naming the
// map) when the map is deleted, with UNAVAILABLE when the server drains, and
// with UNAUTHENTICATED or PERMISSION_DENIED when a credentials reload
// withdraws the caller's read access.
class WatchMapReactor final : public grpc::ServerWriteReactor<topos::v1::NavigateEvent> {
 public:
  static constexpr size_t kMaxQueuedEvents = 256;

  WatchMapReactor(ServiceEnv* env, grpc::CallbackServerContext* context,
                  const topos::v1::WatchMapRequest* request);
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  // The worker task: finds the map and registers the watcher. `routing`:
  // the call's x-topos-map values (server/routing_header.h).
  void Register(std::string map_name, bool include_frame_results,
                const std::vector<std::string>& routing) ABSL_LOCKS_EXCLUDED(mutex_);
  // The watcher's callbacks, called by the map under its watcher lock.
  void Enqueue(const topos::v1::NavigateEvent& event) ABSL_LOCKS_EXCLUDED(mutex_);
  // The map ended the watch (deleted, draining).
  void EndFromMap(const absl::Status& why) ABSL_LOCKS_EXCLUDED(mutex_);
  // Ends the watch from this side (refused, cancelled, access withdrawn, client gone) with
  // `status` unless it has ended already: removes the watcher (outside
  // mutex_) and finishes when nothing is in flight.
  void EndWith(const grpc::Status& status) ABSL_LOCKS_EXCLUDED(mutex_);
  void Run(ReactorActions actions) ABSL_LOCKS_EXCLUDED(mutex_);
  // Starts the next write once registered, unless one is in flight.
  void WriteLocked(ReactorActions* actions) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Finishes once ended, registered or refused, no write in flight and no
  // watcher left on the map.
  void FinishLocked(ReactorActions* actions) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  RpcTimer rpc_timer_{"WatchMap"};
  ServiceEnv* const env_;
  // Set by the constructor before any reaction can run; read-only after.
  CallerCredentials credentials_;
  bool holds_stream_slot_ = false;
  topos::v1::NavigateEvent write_buffer_;  // owned by the write in flight
  absl::Mutex mutex_;
  std::shared_ptr<MapRuntime> runtime_ ABSL_GUARDED_BY(mutex_);
  int watcher_id_ ABSL_GUARDED_BY(mutex_) = 0;  // 0 = none
  bool setup_pending_ ABSL_GUARDED_BY(mutex_) = false;
  bool registered_ ABSL_GUARDED_BY(mutex_) = false;  // metadata sent
  bool ended_ ABSL_GUARDED_BY(mutex_) = false;
  bool finish_called_ ABSL_GUARDED_BY(mutex_) = false;
  bool write_in_flight_ ABSL_GUARDED_BY(mutex_) = false;
  grpc::Status end_status_ ABSL_GUARDED_BY(mutex_);
  std::deque<topos::v1::NavigateEvent> queue_ ABSL_GUARDED_BY(mutex_);
  // Read access on the map, re-checked on credential reloads; set by
  // Register. Last, so it is destroyed first: its destructor waits for a
  // revocation callback still running on the reloading thread.
  std::unique_ptr<AccessControl::Registration> standing_;
};

// Streams a map's archive: header, data chunks of at most kChunkBytes (and
// small enough that a chunk message fits the server's message limit),
// trailer with the CRC-32C of the data.
class ExportMapReactor final : public grpc::ServerWriteReactor<topos::v1::MapArchiveChunk> {
 public:
  static constexpr size_t kChunkBytes = 1 << 20;
  // Room left in a message for the chunk's own framing.
  static constexpr size_t kChunkFramingBytes = 1024;

  ExportMapReactor(ServiceEnv* env, grpc::CallbackServerContext* context,
                   const topos::v1::ExportMapRequest* request);
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  // The worker task: snapshots the map and cuts the archive into chunks.
  // `routing`: the call's x-topos-map values (server/routing_header.h).
  void Prepare(std::string map_name, const std::vector<std::string>& routing)
      ABSL_LOCKS_EXCLUDED(mutex_);
  void Run(ReactorActions actions) ABSL_LOCKS_EXCLUDED(mutex_);
  // Once prepared and with no write in flight: the next chunk's write, or
  // (all written, an error, or cancelled) Finish.
  void NextLocked(ReactorActions* actions) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  RpcTimer rpc_timer_{"ExportMap"};
  ServiceEnv* const env_;
  // Set by the constructor before any reaction can run; read-only after.
  CallerCredentials credentials_;
  bool holds_stream_slot_ = false;
  topos::v1::MapArchiveChunk write_buffer_;  // owned by the write in flight
  absl::Mutex mutex_;
  bool preparing_ ABSL_GUARDED_BY(mutex_) = true;
  bool cancelled_ ABSL_GUARDED_BY(mutex_) = false;
  bool write_in_flight_ ABSL_GUARDED_BY(mutex_) = false;
  bool finish_called_ ABSL_GUARDED_BY(mutex_) = false;
  std::optional<grpc::Status> error_ ABSL_GUARDED_BY(mutex_);
  std::vector<topos::v1::MapArchiveChunk> chunks_ ABSL_GUARDED_BY(mutex_);
  size_t next_chunk_ ABSL_GUARDED_BY(mutex_) = 0;
};

// Receives target, header, data chunks and trailer; verifies size and
// checksum; validates the archive (config, fingerprint, memory) and creates
// the map in one synced batch.
class ImportMapReactor final : public grpc::ServerReadReactor<topos::v1::ImportMapRequest> {
 public:
  ImportMapReactor(ServiceEnv* env, grpc::CallbackServerContext* context, topos::v1::Map* response);
  void OnReadDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  // Applies one message; an error ends the call.
  absl::Status Accept(const topos::v1::ImportMapRequest& request);
  absl::Status Commit();
  // Finishes the call with `status` unless it is finished already.
  void End(grpc::Status status) ABSL_LOCKS_EXCLUDED(mutex_);
  void Run(ReactorActions actions) ABSL_LOCKS_EXCLUDED(mutex_);
  void FinishLocked(grpc::Status status, ReactorActions* actions)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  RpcTimer rpc_timer_{"ImportMap"};
  ServiceEnv* const env_;
  grpc::CallbackServerContext* const context_;
  topos::v1::Map* const response_;
  // Set by the constructor before any reaction can run; read-only after.
  CallerCredentials credentials_;
  bool holds_stream_slot_ = false;
  topos::v1::ImportMapRequest read_buffer_;
  // Only touched from OnReadDone (one read at a time) and then the commit
  // task, which starts after the last read.
  enum class Expect { kTarget, kHeader, kData, kEnd } expect_ = Expect::kTarget;
  std::string map_id_;
  std::string data_;
  // Of env_->import_bytes, for data_; given back when the call ends.
  int64_t reserved_bytes_ = 0;
  uint32_t crc_ = 0;
  topos::v1::MapArchiveTrailer trailer_;
  absl::Mutex mutex_;
  bool finish_called_ ABSL_GUARDED_BY(mutex_) = false;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_MAP_STREAM_REACTORS_H_
