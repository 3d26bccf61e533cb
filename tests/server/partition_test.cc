// A network partition that keeps the TCP connection open, over real gRPC and
// a real RocksDB: a robot's link to the server goes through a loopback proxy
// that stops forwarding (tests/support/blackhole_proxy.h). The server's
// keepalive must find the dead link and end the stream — also when the
// stream had been idle long enough for gRPC to stop sending pings without
// data — so the robot's slot is released and its session, stored, resumes
// over a new link with every frame it had acknowledged.
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/blackhole_proxy.h"
#include "tests/support/loopback_server.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;
using topos::v1::NavigateRequest;

class PartitionTest : public LoopbackServerTest {
 protected:
  void SetUp() override {
    server::ServerOptions options = LoopbackOptions(data_dir());
    // Short keepalive so the test takes seconds; the idle limit off so only
    // the keepalive can end the stream.
    options.keepalive_time_ms = 500;
    options.keepalive_timeout_ms = 500;
    options.limits.idle_session_timeout = absl::InfiniteDuration();
    StartServer(options);
  }

  // Waits (a hang guard, not a timing assertion) until no stream is open.
  bool AwaitNoStreams() {
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(90);
    while (MetricValue(*server_, "topos_active_streams") != 0) {
      if (std::chrono::steady_clock::now() > give_up) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return true;
  }

  void PartitionedStreamEndsAndResumes(std::chrono::milliseconds idle_before_partition) {
    const topos::v1::Map map = CreateTestMap(stub_.get(), "partitioned");
    const std::vector<topos::v1::Frame> frames =
        SyntheticRun({0, 1}, 10, 0, map.descriptor_fingerprint());
    auto proxy = BlackholeProxy::Start(server_->port());
    ASSERT_TRUE(proxy.ok()) << proxy.status();
    auto robot_stub = topos::v1::Topos::NewStub(grpc::CreateChannel(
        absl::StrCat("127.0.0.1:", (*proxy)->port()), grpc::InsecureChannelCredentials()));

    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    auto stream = robot_stub->Navigate(&context);
    NavigateRequest open;
    *open.mutable_open() = OpenFor(map.name(), "robot-p");
    open.mutable_open()->set_acknowledgement_window(2);
    ASSERT_TRUE(stream->Write(open));
    NavigateEvent event;
    ASSERT_TRUE(stream->Read(&event));
    ASSERT_TRUE(event.has_session_opened());
    const std::string token = event.session_opened().resume_token();

    // Ten frames, each acknowledged (window 2: an acknowledgement at least
    // every frame).
    uint64_t acknowledged = 0;
    for (int i = 0; i < 10; ++i) {
      NavigateRequest request;
      *request.mutable_frame() = frames[i];
      ASSERT_TRUE(stream->Write(request));
    }
    while (acknowledged < 10 && stream->Read(&event)) {
      if (event.has_acknowledgement()) {
        acknowledged = event.acknowledgement().sequence_number();
      }
    }
    ASSERT_EQ(acknowledged, 10u);
    EXPECT_EQ(MetricValue(*server_, "topos_active_streams"), 1);

    std::this_thread::sleep_for(idle_before_partition);
    (*proxy)->Partition();
    ASSERT_TRUE(AwaitNoStreams()) << "the server never found the partitioned link dead";

    // The robot's slot is free and its session stored: a resume over a new
    // link continues after frame 10.
    NavigateRequest resume;
    *resume.mutable_open() = OpenFor(map.name(), "robot-p");
    resume.mutable_open()->set_resume_token(token);
    resume.mutable_open()->set_last_acknowledged_sequence_number(acknowledged);
    std::vector<NavigateRequest> requests = {resume};
    for (size_t i = 10; i < frames.size(); ++i) {
      NavigateRequest request;
      *request.mutable_frame() = frames[i];
      requests.push_back(request);
    }
    SessionResult resumed = RunRequests(stub_.get(), requests);
    ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
    ASSERT_FALSE(resumed.events.empty());
    ASSERT_TRUE(resumed.events.front().has_session_opened());
    EXPECT_TRUE(resumed.events.front().session_opened().resumed());
    int results = 0;
    for (const NavigateEvent& e : resumed.events) {
      if (!e.has_frame_result()) continue;
      ++results;
      EXPECT_NE(e.frame_result().status(), topos::v1::FRAME_STATUS_DUPLICATE)
          << "frame " << e.frame_result().sequence_number();
    }
    EXPECT_EQ(results, static_cast<int>(frames.size()) - 10);

    context.TryCancel();
    stream->Finish().IgnoreError();
  }
};

TEST_F(PartitionTest, APartitionRightAfterTrafficIsFoundByKeepalive) {
  PartitionedStreamEndsAndResumes(std::chrono::milliseconds(0));
}

// gRPC limits the pings it sends with no data between them
// (GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA); a robot that sat still through
// several keepalive periods and then lost its link must still be found by
// keepalive, not only by the idle limit (off here).
TEST_F(PartitionTest, APartitionAfterAnIdleSpellIsFoundByKeepalive) {
  PartitionedStreamEndsAndResumes(std::chrono::milliseconds(3000));
}

}  // namespace
}  // namespace topos::testing
