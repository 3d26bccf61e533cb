#include "server/metrics.h"

namespace topos::server {
namespace {

// 100 us .. ~10 s, factor ~2.5: covers a cached descriptor up to a large
// SVM retraining or an fsync on a slow disk.
prometheus::Histogram::BucketBoundaries LatencyBuckets() {
  return {0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
          0.05,   0.1,     0.25,   0.5,   1.0,    2.5,   5.0,  10.0};
}

}  // namespace

ServerMetrics::ServerMetrics(const std::string& version)
    : registry_(std::make_shared<prometheus::Registry>()) {
  frames_processed_ = &prometheus::BuildCounter()
                           .Name("topos_frames_processed_total")
                           .Help("Frames processed by Navigate, by outcome")
                           .Register(*registry_);
  stage_duration_ = &prometheus::BuildHistogram()
                         .Name("topos_stage_duration_seconds")
                         .Help("Time per frame spent in each pipeline stage")
                         .Register(*registry_);
  const char* stage_names[] = {"decode", "descriptor", "detect", "memory", "persist"};
  for (int i = 0; i < 5; ++i) {
    stage_histograms_[i] = &stage_duration_->Add({{"stage", stage_names[i]}}, LatencyBuckets());
  }
  frame_event_latency_ =
      &prometheus::BuildHistogram()
           .Name("topos_frame_event_latency_seconds")
           .Help("Navigate: from a frame's request read to its FrameResult or FrameError written")
           .Register(*registry_)
           .Add({}, LatencyBuckets());
  places_learned_ = &prometheus::BuildCounter()
                         .Name("topos_places_learned_total")
                         .Help("Places learned, all maps")
                         .Register(*registry_)
                         .Add({});
  auto& recognitions = prometheus::BuildCounter()
                           .Name("topos_recognitions_total")
                           .Help("Place memory decisions on detected places, by result")
                           .Register(*registry_);
  recognitions_recognized_ = &recognitions.Add({{"result", "recognized"}});
  recognitions_learned_ = &recognitions.Add({{"result", "learned"}});
  active_streams_ = &prometheus::BuildGauge()
                         .Name("topos_active_streams")
                         .Help("Open Navigate and WatchMap streams")
                         .Register(*registry_)
                         .Add({});
  stream_queue_depth_ = &prometheus::BuildGauge()
                             .Name("topos_stream_queue_depth")
                             .Help("Frames waiting in stream queues, all streams")
                             .Register(*registry_)
                             .Add({});
  import_buffered_bytes_ = &prometheus::BuildGauge()
                                .Name("topos_import_buffered_bytes")
                                .Help("Archive bytes ImportMap calls hold before their commit")
                                .Register(*registry_)
                                .Add({});
  backpressure_events_ = &prometheus::BuildCounter()
                              .Name("topos_backpressure_events_total")
                              .Help("Times a stream stopped reading because its queue was full")
                              .Register(*registry_)
                              .Add({});
  rpc_duration_ = &prometheus::BuildHistogram()
                       .Name("topos_rpc_duration_seconds")
                       .Help("RPC duration by method and status code")
                       .Register(*registry_);
  db_write_duration_ = &prometheus::BuildHistogram()
                            .Name("topos_db_write_duration_seconds")
                            .Help("Duration of RocksDB write batches")
                            .Register(*registry_)
                            .Add({}, LatencyBuckets());
  db_write_errors_ = &prometheus::BuildCounter()
                          .Name("topos_db_write_errors_total")
                          .Help("Failed RocksDB write batches")
                          .Register(*registry_)
                          .Add({});
  db_write_bytes_ = &prometheus::BuildCounter()
                         .Name("topos_db_write_bytes_total")
                         .Help("Bytes of keys and values in successful RocksDB write batches")
                         .Register(*registry_)
                         .Add({});
  prometheus::BuildGauge()
      .Name("topos_build_info")
      .Help("Build metadata; always 1")
      .Register(*registry_)
      .Add({{"version", version}})
      .Set(1);
}

void ServerMetrics::CountFrame(const std::string& status) {
  frames_processed_->Add({{"status", status}}).Increment();
}

void ServerMetrics::ObserveStage(Stage stage, double seconds) {
  stage_histograms_[static_cast<int>(stage)]->Observe(seconds);
}

void ServerMetrics::CountRecognition(bool recognized) {
  (recognized ? recognitions_recognized_ : recognitions_learned_)->Increment();
}

void ServerMetrics::ObserveRpc(const std::string& method, const std::string& code, double seconds) {
  rpc_duration_->Add({{"method", method}, {"code", code}}, LatencyBuckets()).Observe(seconds);
}

}  // namespace topos::server
