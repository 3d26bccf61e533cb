// FrameLatency: one Navigate stream's frame→event clock, for
// topos_frame_event_latency_seconds — from the moment a frame's request has
// been read off the stream to the moment the write of its FrameResult (or
// FrameError) completes, so it holds everything a robot waits for on the
// server: the stream's queue, the worker pool, the pipeline, the durable
// commit of a place and the outbox behind a slow reader.
//
// Frames are matched to their events by sequence number (every frame gets
// exactly one of the two). A frame that never gets one (the stream ended
// first) is forgotten with the stream; at most kMaxPending frames are timed
// at once, so a client that floods the stream cannot grow it.
//
// Not thread-safe: the stream calls it under its own mutex.
#ifndef TOPOS_SERVER_FRAME_LATENCY_H_
#define TOPOS_SERVER_FRAME_LATENCY_H_

#include <chrono>
#include <cstdint>
#include <unordered_map>

#include "server/metrics.h"
#include "topos/v1/navigate.pb.h"

namespace topos::server {

class FrameLatency {
 public:
  static constexpr size_t kMaxPending = 4096;

  explicit FrameLatency(ServerMetrics* metrics) : metrics_(metrics) {}

  // `request` was just read; starts its clock if it carries a frame.
  void Read(const topos::v1::NavigateRequest& request);
  // `event` was just written; stops its frame's clock if it is a frame's
  // FrameResult or FrameError.
  void Written(const topos::v1::NavigateEvent& event);

 private:
  ServerMetrics* const metrics_;
  std::unordered_map<uint64_t, std::chrono::steady_clock::time_point> read_at_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_FRAME_LATENCY_H_
