// FrameLatency: one sample per frame, taken when its FrameResult or
// FrameError is written, none for other events or unknown frames, and a
// bounded number of frames timed at once.
#include "server/frame_latency.h"

#include <thread>

#include "gtest/gtest.h"
#include "prometheus/registry.h"

namespace topos::server {
namespace {

prometheus::ClientMetric::Histogram Latencies(ServerMetrics& metrics) {
  for (const auto& family : metrics.registry()->Collect()) {
    if (family.name == "topos_frame_event_latency_seconds") {
      EXPECT_EQ(family.metric.size(), 1u);  // no labels
      return family.metric.at(0).histogram;
    }
  }
  ADD_FAILURE() << "topos_frame_event_latency_seconds is not exported";
  return {};
}

topos::v1::NavigateRequest FrameRequest(uint64_t sequence_number) {
  topos::v1::NavigateRequest request;
  request.mutable_frame()->set_sequence_number(sequence_number);
  return request;
}

TEST(FrameLatencyTest, OneSamplePerFrameWhenItsEventIsWritten) {
  ServerMetrics metrics("test");
  FrameLatency latency(&metrics);
  topos::v1::NavigateRequest open;
  open.mutable_open()->set_robot_id("r");
  latency.Read(open);  // not a frame
  latency.Read(FrameRequest(1));
  latency.Read(FrameRequest(2));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));

  topos::v1::NavigateEvent opened;
  opened.mutable_session_opened();
  latency.Written(opened);
  EXPECT_EQ(Latencies(metrics).sample_count, 0u);

  topos::v1::NavigateEvent result;
  result.mutable_frame_result()->set_sequence_number(1);
  latency.Written(result);
  topos::v1::NavigateEvent error;
  error.mutable_frame_error()->set_sequence_number(2);
  latency.Written(error);
  const auto after = Latencies(metrics);
  EXPECT_EQ(after.sample_count, 2u);
  EXPECT_GE(after.sample_sum, 2 * 0.02);  // from the read, not from the write

  // Written once only, and never for a frame that was not read.
  latency.Written(result);
  topos::v1::NavigateEvent stranger;
  stranger.mutable_frame_result()->set_sequence_number(99);
  latency.Written(stranger);
  EXPECT_EQ(Latencies(metrics).sample_count, 2u);
}

TEST(FrameLatencyTest, TimesAtMostMaxPendingFramesAtOnce) {
  ServerMetrics metrics("test");
  FrameLatency latency(&metrics);
  const uint64_t flood = FrameLatency::kMaxPending + 10;
  for (uint64_t i = 1; i <= flood; ++i) latency.Read(FrameRequest(i));
  for (uint64_t i = 1; i <= flood; ++i) {
    topos::v1::NavigateEvent result;
    result.mutable_frame_result()->set_sequence_number(i);
    latency.Written(result);
  }
  EXPECT_EQ(Latencies(metrics).sample_count, FrameLatency::kMaxPending);
}

}  // namespace
}  // namespace topos::server
