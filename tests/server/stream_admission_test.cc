// Navigate admission over real loopback gRPC: a robot's stream slots
// (max_streams_per_robot) are claimed only after the session header is
// validated, so invalid headers neither take nor leak a robot's slots.
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/loopback_server.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

// A Navigate stream held open after its SessionOpened event.
struct OpenStream {
  grpc::ClientContext context;
  std::unique_ptr<grpc::ClientReaderWriter<topos::v1::NavigateRequest, NavigateEvent>> stream;
  NavigateEvent first;
  bool ok = false;

  OpenStream(topos::v1::Topos::Stub* stub, const topos::v1::OpenSession& open) {
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    stream = stub->Navigate(&context);
    topos::v1::NavigateRequest request;
    *request.mutable_open() = open;
    ok = stream->Write(request) && stream->Read(&first) && first.has_session_opened();
  }
  grpc::Status Close() {
    stream->WritesDone();
    NavigateEvent event;
    while (stream->Read(&event)) {
    }
    return stream->Finish();
  }
};

class StreamAdmissionTest : public LoopbackServerTest {
 protected:
  void SetUp() override {
    server::ServerOptions options = LoopbackOptions(data_dir());
    options.limits.max_streams_per_robot = 2;
    ASSERT_NO_FATAL_FAILURE(StartServer(options));
    map_ = CreateTestMap(stub_.get(), "admission");
  }

  // Twenty headers that fail validation for robot `robot` (or whose robot id
  // is itself invalid), with the status code each must get.
  std::vector<std::pair<topos::v1::OpenSession, grpc::StatusCode>> InvalidHeaders(
      const std::string& robot) {
    std::vector<std::pair<topos::v1::OpenSession, grpc::StatusCode>> headers;
    for (int i = 0; i < 4; ++i) {
      headers.push_back({OpenFor("not-a-map-name", robot), grpc::StatusCode::INVALID_ARGUMENT});
      headers.push_back({OpenFor("maps/Bad_Id", robot), grpc::StatusCode::INVALID_ARGUMENT});
      topos::v1::OpenSession bad_token = OpenFor(map_.name(), robot);
      bad_token.set_resume_token("no-dot-in-it");
      headers.push_back({bad_token, grpc::StatusCode::INVALID_ARGUMENT});
      headers.push_back({OpenFor(map_.name(), ""), grpc::StatusCode::INVALID_ARGUMENT});
      headers.push_back(
          {OpenFor(map_.name(), robot + " with spaces"), grpc::StatusCode::INVALID_ARGUMENT});
    }
    return headers;
  }

  topos::v1::Map map_;
};

TEST_F(StreamAdmissionTest, InvalidHeadersNeitherTakeNorLeakARobotsSlots) {
  // The robot holds both of its slots.
  OpenStream first(stub_.get(), OpenFor(map_.name(), "robot-1"));
  OpenStream second(stub_.get(), OpenFor(map_.name(), "robot-1"));
  ASSERT_TRUE(first.ok && second.ok);

  // Invalid headers naming that robot get their validation error, not
  // "robot already has 2 streams": validation comes before the slot.
  const auto headers = InvalidHeaders("robot-1");
  ASSERT_EQ(headers.size(), 20u);
  std::vector<SessionResult> results(headers.size());
  std::vector<std::thread> threads;
  for (size_t i = 0; i < headers.size(); ++i) {
    threads.emplace_back([&, i] { results[i] = RunSession(stub_.get(), headers[i].first, {}); });
  }
  for (auto& thread : threads) thread.join();
  for (size_t i = 0; i < headers.size(); ++i) {
    EXPECT_EQ(results[i].status.error_code(), headers[i].second)
        << i << ": " << results[i].status.error_message();
  }
  // An unknown map is found out before the slot is claimed, too.
  EXPECT_EQ(RunSession(stub_.get(), OpenFor("maps/nowhere", "robot-1"), {}).status.error_code(),
            grpc::StatusCode::NOT_FOUND);

  // The limit itself still holds for a valid header.
  SessionResult third = RunSession(stub_.get(), OpenFor(map_.name(), "robot-1"), {});
  EXPECT_EQ(third.status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
      << third.status.error_message();
  EXPECT_TRUE(first.Close().ok());
  EXPECT_TRUE(second.Close().ok());

  // Headers that pass validation but fail later (a forged token) claim a
  // slot and must give it back; so must everything above.
  for (int i = 0; i < 20; ++i) {
    topos::v1::OpenSession forged = OpenFor(map_.name(), "robot-1");
    forged.set_resume_token("0123456789abcdef.forged");
    EXPECT_EQ(RunSession(stub_.get(), forged, {}).status.error_code(), grpc::StatusCode::NOT_FOUND);
  }
  for (const auto& [header, code] : InvalidHeaders("robot-1")) {
    EXPECT_EQ(RunSession(stub_.get(), header, {}).status.error_code(), code);
  }
  // Both slots are free again: two streams of the robot open at once.
  OpenStream again_first(stub_.get(), OpenFor(map_.name(), "robot-1"));
  OpenStream again_second(stub_.get(), OpenFor(map_.name(), "robot-1"));
  EXPECT_TRUE(again_first.ok);
  EXPECT_TRUE(again_second.ok);
  EXPECT_TRUE(again_first.Close().ok());
  EXPECT_TRUE(again_second.Close().ok());
}

}  // namespace
}  // namespace topos::testing
