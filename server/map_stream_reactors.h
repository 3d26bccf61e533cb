// The map-level streaming RPCs: WatchMap, ExportMap and ImportMap.
//
// Each is a callback reactor that owns its state, keeps at most one read or
// write in flight, does its blocking work (map loading, RocksDB snapshots,
// imports) on the WorkerPool, and deletes itself in OnDone. Thread-safe as
// gRPC requires: reactions and worker tasks synchronise on the reactor's
// mutex, and Finish is called exactly once, when nothing else can touch the
// reactor any more.
#ifndef TOPOS_SERVER_MAP_STREAM_REACTORS_H_
#define TOPOS_SERVER_MAP_STREAM_REACTORS_H_

#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "grpcpp/grpcpp.h"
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
// map) when the map is deleted and with UNAVAILABLE when the server drains.
class WatchMapReactor final : public grpc::ServerWriteReactor<topos::v1::NavigateEvent> {
 public:
  static constexpr size_t kMaxQueuedEvents = 256;

  WatchMapReactor(ServiceEnv* env, grpc::CallbackServerContext* context,
                  const topos::v1::WatchMapRequest* request);
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  void Register(std::string map_name, bool include_frame_results);
  void Enqueue(const topos::v1::NavigateEvent& event);
  // The map ended the watch (deleted, draining).
  void EndFromMap(const absl::Status& why);
  // Called with mutex_ held; returns true if the caller must call Finish.
  bool ShouldFinishLocked();
  void StartNextWriteLocked(bool* start_write);

  RpcTimer rpc_timer_{"WatchMap"};
  ServiceEnv* const env_;
  bool holds_stream_slot_ = false;
  std::mutex mutex_;
  std::shared_ptr<MapRuntime> runtime_;         // guarded by mutex_
  int watcher_id_ = 0;                          // guarded by mutex_; 0 = none
  bool setup_pending_ = false;                  // guarded by mutex_
  bool registered_ = false;                     // guarded by mutex_; metadata sent
  bool ended_ = false;                          // guarded by mutex_
  bool finish_called_ = false;                  // guarded by mutex_
  bool write_in_flight_ = false;                // guarded by mutex_
  grpc::Status end_status_;                     // guarded by mutex_
  std::deque<topos::v1::NavigateEvent> queue_;  // guarded by mutex_
  topos::v1::NavigateEvent write_buffer_;       // owned by the write in flight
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
  void Prepare(std::string map_name);
  // With mutex_ held: the next action.
  void NextLocked(bool* start_write, std::optional<grpc::Status>* finish);

  RpcTimer rpc_timer_{"ExportMap"};
  ServiceEnv* const env_;
  bool holds_stream_slot_ = false;
  std::mutex mutex_;
  bool preparing_ = true;                           // guarded by mutex_
  bool cancelled_ = false;                          // guarded by mutex_
  bool write_in_flight_ = false;                    // guarded by mutex_
  bool finish_called_ = false;                      // guarded by mutex_
  std::optional<grpc::Status> error_;               // guarded by mutex_
  std::vector<topos::v1::MapArchiveChunk> chunks_;  // guarded by mutex_
  size_t next_chunk_ = 0;                           // guarded by mutex_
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
  // Sets finish_called_ once; true for the caller that must call Finish
  // (outside mutex_).
  bool ClaimFinish();
  // Applies one message; an error ends the call.
  absl::Status Accept(const topos::v1::ImportMapRequest& request);
  absl::Status Commit();

  RpcTimer rpc_timer_{"ImportMap"};
  ServiceEnv* const env_;
  grpc::CallbackServerContext* const context_;
  topos::v1::Map* const response_;
  bool holds_stream_slot_ = false;
  topos::v1::ImportMapRequest read_buffer_;
  // Only touched from OnReadDone (one read at a time) and then the commit
  // task, which starts after the last read.
  enum class Expect { kTarget, kHeader, kData, kEnd } expect_ = Expect::kTarget;
  std::string map_id_;
  std::string data_;
  uint32_t crc_ = 0;
  topos::v1::MapArchiveTrailer trailer_;
  std::mutex mutex_;
  bool finish_called_ = false;  // guarded by mutex_
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_MAP_STREAM_REACTORS_H_
