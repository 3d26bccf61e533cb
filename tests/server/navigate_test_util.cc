#include "tests/server/navigate_test_util.h"

#include <thread>

#include "gtest/gtest.h"
#include "prometheus/registry.h"

namespace topos::testing {

std::vector<topos::v1::Frame> SyntheticRun(const std::vector<int>& places, int frames_per_place,
                                           int transition, uint64_t fingerprint,
                                           uint64_t first_sequence) {
  std::vector<topos::v1::Frame> frames;
  uint64_t sequence = first_sequence;
  int transition_frame = static_cast<int>(first_sequence) * 1000;
  for (int place : places) {
    for (int i = 0; i < frames_per_place; ++i) {
      topos::v1::Frame frame;
      frame.set_sequence_number(sequence++);
      *frame.mutable_precomputed_descriptor() =
          SyntheticDescriptor(place, static_cast<int>(sequence), fingerprint);
      frames.push_back(std::move(frame));
    }
    for (int i = 0; i < transition; ++i) {
      topos::v1::Frame frame;
      frame.set_sequence_number(sequence++);
      *frame.mutable_precomputed_descriptor() =
          SyntheticDescriptor(-1, transition_frame++, fingerprint);
      frames.push_back(std::move(frame));
    }
  }
  return frames;
}

int SessionResult::Count(topos::v1::NavigateEvent::EventCase kind) const {
  int count = 0;
  for (const auto& event : events) count += event.event_case() == kind;
  return count;
}

SessionResult RunRequests(topos::v1::Topos::Stub* stub,
                          const std::vector<topos::v1::NavigateRequest>& requests) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto stream = stub->Navigate(&context);
  SessionResult result;
  std::thread reader([&] {
    topos::v1::NavigateEvent event;
    while (stream->Read(&event)) result.events.push_back(event);
  });
  for (const auto& request : requests) {
    if (!stream->Write(request)) break;
  }
  stream->WritesDone();
  reader.join();
  result.status = stream->Finish();
  return result;
}

SessionResult RunSession(topos::v1::Topos::Stub* stub, const topos::v1::OpenSession& open,
                         const std::vector<topos::v1::Frame>& frames) {
  std::vector<topos::v1::NavigateRequest> requests(1);
  *requests[0].mutable_open() = open;
  for (const auto& frame : frames) {
    requests.emplace_back();
    *requests.back().mutable_frame() = frame;
  }
  return RunRequests(stub, requests);
}

topos::v1::OpenSession OpenFor(const std::string& map, const std::string& robot) {
  topos::v1::OpenSession open;
  open.set_map(map);
  open.set_robot_id(robot);
  return open;
}

topos::v1::Map CreateTestMap(topos::v1::Topos::Stub* stub, const std::string& id,
                             const topos::v1::MapConfig& config) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  topos::v1::CreateMapRequest request;
  request.set_map_id(id);
  *request.mutable_map()->mutable_config() = config;
  topos::v1::Map map;
  const grpc::Status status = stub->CreateMap(&context, request, &map);
  EXPECT_TRUE(status.ok()) << id << ": " << status.error_message();
  return map;
}

SessionResult RunSessionRetryingAborted(topos::v1::Topos::Stub* stub,
                                        const topos::v1::OpenSession& open,
                                        const std::vector<topos::v1::Frame>& frames,
                                        std::chrono::milliseconds timeout) {
  const auto give_up = std::chrono::steady_clock::now() + timeout;
  while (true) {
    SessionResult result = RunSession(stub, open, frames);
    if (result.status.error_code() != grpc::StatusCode::ABORTED ||
        std::chrono::steady_clock::now() >= give_up) {
      return result;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

double MetricValue(server::ToposServer& server, const std::string& family) {
  for (const auto& collected : server.metrics().registry()->Collect()) {
    if (collected.name != family) continue;
    double sum = 0;
    for (const auto& metric : collected.metric) sum += metric.counter.value + metric.gauge.value;
    return sum;
  }
  return -1;
}

}  // namespace topos::testing
