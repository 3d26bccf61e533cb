// ServerMetrics: the server's Prometheus metrics (docs/metrics.md lists them;
// names follow Prometheus's conventions: `topos_` prefix, base units,
// `_total` counters). No label carries a robot or map id: every label has a
// bounded set of values.
//
// One instance per server; the registry is exposed by the process's single
// prometheus::Exposer (its destructor costs ~1.3 s, so tests run without
// one). Thread-safe: prometheus-cpp metrics are atomic, and the per-label
// children are created up front or under the family's own lock.
#ifndef TOPOS_SERVER_METRICS_H_
#define TOPOS_SERVER_METRICS_H_

#include <memory>
#include <string>

#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace topos::server {

// The pipeline stages timed in topos_stage_duration_seconds{stage}.
enum class Stage { kDecode, kDescriptor, kDetect, kMemory, kPersist };

class ServerMetrics {
 public:
  explicit ServerMetrics(const std::string& version);
  ServerMetrics(const ServerMetrics&) = delete;
  ServerMetrics& operator=(const ServerMetrics&) = delete;

  const std::shared_ptr<prometheus::Registry>& registry() const { return registry_; }

  // `status`: a FrameStatus name ("coherent", "uninformative",
  // "incoherent", "duplicate", "first") or "error".
  void CountFrame(const std::string& status);
  void ObserveStage(Stage stage, double seconds);
  // A frame's request read -> its FrameResult/FrameError written
  // (server/frame_latency.h).
  void ObserveFrameEventLatency(double seconds) { frame_event_latency_->Observe(seconds); }
  void CountPlaceLearned() { places_learned_->Increment(); }
  // `recognized`: result="recognized", else "learned".
  void CountRecognition(bool recognized);
  prometheus::Gauge& active_streams() { return *active_streams_; }
  prometheus::Gauge& stream_queue_depth() { return *stream_queue_depth_; }
  // Archive bytes ImportMap calls hold before their commit (ByteBudget).
  prometheus::Gauge& import_buffered_bytes() { return *import_buffered_bytes_; }
  void CountBackpressure() { backpressure_events_->Increment(); }
  // `method`: the RPC's short name ("CreateMap"); `code`: a grpc::StatusCode
  // name ("OK", "NOT_FOUND").
  void ObserveRpc(const std::string& method, const std::string& code, double seconds);
  void ObserveDbWrite(double seconds) { db_write_duration_->Observe(seconds); }
  void CountDbWriteError() { db_write_errors_->Increment(); }
  // Keys and values handed to RocksDB in successful write batches.
  void CountDbWriteBytes(double bytes) { db_write_bytes_->Increment(bytes); }
  double db_write_bytes() const { return db_write_bytes_->Value(); }

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  prometheus::Family<prometheus::Counter>* frames_processed_;
  prometheus::Family<prometheus::Histogram>* stage_duration_;
  prometheus::Histogram* stage_histograms_[5];
  prometheus::Histogram* frame_event_latency_;
  prometheus::Counter* places_learned_;
  prometheus::Counter* recognitions_recognized_;
  prometheus::Counter* recognitions_learned_;
  prometheus::Gauge* active_streams_;
  prometheus::Gauge* stream_queue_depth_;
  prometheus::Gauge* import_buffered_bytes_;
  prometheus::Counter* backpressure_events_;
  prometheus::Family<prometheus::Histogram>* rpc_duration_;
  prometheus::Histogram* db_write_duration_;
  prometheus::Counter* db_write_errors_;
  prometheus::Counter* db_write_bytes_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_METRICS_H_
