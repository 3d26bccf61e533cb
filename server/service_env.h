// ServiceEnv: what every RPC handler of the Topos service shares — the map
// registry, the worker pool, metrics, the image decoder, limits, stream
// accounting and the draining flag.
//
// Ownership: owned by ToposServer, outlives every RPC. Thread-safe.
#ifndef TOPOS_SERVER_SERVICE_ENV_H_
#define TOPOS_SERVER_SERVICE_ENV_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/access_control.h"
#include "server/image_decoder.h"
#include "server/byte_budget.h"
#include "server/map_registry.h"
#include "server/metrics.h"
#include "server/robot_session.h"
#include "server/worker_pool.h"

namespace grpc {
class Status;
}  // namespace grpc

namespace topos::server {

struct ServiceLimits {
  // Open Navigate + WatchMap + ExportMap + ImportMap streams, in total.
  int max_streams = 256;
  // Open Navigate streams of one robot id.
  int max_streams_per_robot = 2;
  // Navigate streams of one caller (server/access_control.h) that have not
  // sent their first message yet; under open access, where every caller is
  // "anonymous", of one connection. Such streams have shown no right to any
  // map, so they may take only this part of max_streams, and one caller's
  // (connection's) flood leaves the others' robots their slots.
  int max_unopened_streams = 64;
  // A Navigate stream whose first message (`open`) has not arrived within
  // this time ends with DEADLINE_EXCEEDED naming `open`.
  absl::Duration open_session_timeout = absl::Seconds(10);
  // A Navigate stream that makes no progress (no request read, no event
  // written) for this long ends with DEADLINE_EXCEEDED, its session stored
  // for a resume. absl::InfiniteDuration() = never.
  absl::Duration idle_session_timeout = absl::Seconds(120);
  // Frames buffered per Navigate stream before it stops reading.
  int stream_queue_depth = 8;
  // Events buffered per stream before its processing pauses (a client that
  // does not read stops the server reading its frames).
  int max_pending_events = 64;
  // Largest image, in pixels.
  int64_t max_image_pixels = 16 << 20;
  // Frames per Recognize call.
  int max_recognize_frames = 1000;
  // Largest archive ImportMap accepts.
  int64_t max_archive_bytes = int64_t{1} << 30;
  // Archive bytes all ImportMap calls that have not committed may hold
  // together (server/byte_budget.h); the chunk that would pass it ends its
  // call with RESOURCE_EXHAUSTED. A commit briefly adds a parsed copy of its
  // archive (about as large again) on top.
  int64_t max_import_bytes_in_flight = int64_t{1} << 30;
  // The gRPC message size limit (ServerOptions::max_message_bytes, set by
  // ToposServer): ExportMap's data chunks stay below it.
  int max_message_bytes = 16 << 20;
  SessionOptions session;
};

// Counts open streams against the limits.
class StreamSlots {
 public:
  explicit StreamSlots(const ServiceLimits& limits) : limits_(limits) {}
  // False when the total limit is reached.
  bool AcquireStream();
  void ReleaseStream();
  // False when the robot has max_streams_per_robot Navigate streams.
  bool AcquireRobot(const std::string& robot_id);
  void ReleaseRobot(const std::string& robot_id);
  // False when `waiter` (a caller or connection) has max_unopened_streams
  // streams that have not sent their first message.
  bool AcquireUnopened(const std::string& waiter);
  void ReleaseUnopened(const std::string& waiter);

 private:
  // Acquire/Release of one per-key count.
  static bool AcquireKeyed(std::map<std::string, int>* counts, const std::string& key, int limit);
  static void ReleaseKeyed(std::map<std::string, int>* counts, const std::string& key);

  const ServiceLimits limits_;
  absl::Mutex mutex_;
  int streams_ ABSL_GUARDED_BY(mutex_) = 0;
  std::map<std::string, int> robots_ ABSL_GUARDED_BY(mutex_);
  std::map<std::string, int> unopened_ ABSL_GUARDED_BY(mutex_);
};

struct ServiceEnv {
  ServiceEnv(MapRegistry* registry_in, WorkerPool* pool_in, ServerMetrics* metrics_in,
             AccessControl* access_in, const ServiceLimits& limits_in)
      : registry(registry_in),
        pool(pool_in),
        metrics(metrics_in),
        access(access_in),
        limits(limits_in),
        decoder(limits_in.max_image_pixels),
        slots(limits_in),
        import_bytes(limits_in.max_import_bytes_in_flight) {}

  MapRegistry* const registry;
  WorkerPool* const pool;
  // Recognize runs here, not on `pool`: a long query (up to
  // max_recognize_frames frames to decode and describe) then takes only
  // these threads, and streams and the other RPCs keep theirs. Null: `pool`.
  WorkerPool* query_pool = nullptr;
  ServerMetrics* const metrics;
  // Who may do what; every handler asks it first.
  AccessControl* const access;
  const ServiceLimits limits;
  const ImageDecoder decoder;
  StreamSlots slots;
  // What the ImportMap calls in flight buffer, together.
  ByteBudget import_bytes;
  // Set at the start of drain: new streams get UNAVAILABLE.
  std::atomic<bool> draining{false};
};

// absl and gRPC share the canonical code numbering.
grpc::Status ToGrpcStatus(const absl::Status& status);

// "OK", "NOT_FOUND", ... for metrics labels.
const char* CodeName(int code);

}  // namespace topos::server

#endif  // TOPOS_SERVER_SERVICE_ENV_H_
