// The camera bridge's client library against a real topos-server process.
#include "client/navigation_client.h"

#include <signal.h>

#include <atomic>
#include <chrono>
#include <future>
#include <string>

#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/support/descriptor_frames.h"
#include "tests/support/test_data.h"

namespace topos::client {
namespace {

class NavigationClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto server =
        testing::ServerProcess::Start(testing::ServerBinaryPath(), scratch_.path().string());
    if (absl::IsNotFound(server.status())) GTEST_SKIP() << "topos-server binary not built";
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
  }

  testing::ScratchDir scratch_;
  std::unique_ptr<testing::ServerProcess> server_;
};

TEST_F(NavigationClientTest, StreamsFramesAndEveryOneIsAcknowledged) {
  auto client = NavigationClient::Create(server_->target());
  ASSERT_TRUE(client.ok()) << client.status();
  auto map = (*client)->GetOrCreateMap("bridge", v1::MapConfig());
  ASSERT_TRUE(map.ok()) << map.status();
  // A second call finds the map instead of failing.
  auto again = (*client)->GetOrCreateMap("bridge", v1::MapConfig());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->name(), map->name());

  std::atomic<int> results{0};
  auto session = (*client)->OpenSession("bridge", "robot-1", [&](const v1::NavigateEvent& e) {
    if (e.has_frame_result()) ++results;
  });
  ASSERT_TRUE(session.ok()) << session.status();
  EXPECT_FALSE((*session)->resume_token().empty());
  constexpr int kFrames = 40;
  for (int i = 1; i <= kFrames; ++i) {
    ASSERT_TRUE((*session)
                    ->Send(testing::ConstantDescriptorFrame(i, map->descriptor_fingerprint(), 1.0f))
                    .ok());
  }
  ASSERT_TRUE((*session)->Finish().ok());
  EXPECT_EQ(results.load(), kFrames);
  EXPECT_EQ((*session)->last_acknowledged(), static_cast<uint64_t>(kFrames));
  EXPECT_EQ((*session)->reconnects(), 0);
}

TEST_F(NavigationClientTest, UnknownMapIsRefusedNotRetried) {
  auto client = NavigationClient::Create(server_->target());
  ASSERT_TRUE(client.ok());
  auto session = (*client)->OpenSession("no-such-map", "robot-1", nullptr);
  EXPECT_TRUE(absl::IsNotFound(session.status())) << session.status();
}

// Regression: refused frames were never acknowledged, so a bridge whose
// frames were all refused (here: garbage JPEG bytes) blocked in Send once
// max_unacknowledged_frames were outstanding (a hang fails this test by
// ctest's timeout). Each refusal is still reported.
TEST_F(NavigationClientTest, RefusedFramesAreAcknowledgedSoSendNeverStalls) {
  ClientOptions options;
  options.max_unacknowledged_frames = 32;  // above the server's checkpoint interval (16)
  auto client = NavigationClient::Create(server_->target(), options);
  ASSERT_TRUE(client.ok());
  auto map = (*client)->GetOrCreateMap("bridge", v1::MapConfig());
  ASSERT_TRUE(map.ok()) << map.status();
  std::atomic<int> errors{0};
  auto session = (*client)->OpenSession("bridge", "robot-1", [&](const v1::NavigateEvent& e) {
    if (e.has_frame_error()) ++errors;
  });
  ASSERT_TRUE(session.ok()) << session.status();
  constexpr int kFrames = 100;  // 3x the client's window
  for (int i = 1; i <= kFrames; ++i) {
    v1::Frame frame;
    frame.set_sequence_number(i);
    frame.mutable_encoded_image()->set_data("not a jpeg");
    ASSERT_TRUE((*session)->Send(frame).ok());
  }
  ASSERT_TRUE((*session)->Finish().ok());
  EXPECT_EQ(errors.load(), kFrames);
  EXPECT_EQ((*session)->last_acknowledged(), static_cast<uint64_t>(kFrames));
}

// Regression (RELIABILITY.md §9): acknowledgements come with the server's
// checkpoints (every 16 frames by default), so a client window below that
// waited for an acknowledgement only frames it could not send would bring.
// The library states its window in OpenSession and the server acknowledges
// at least every window / 2 frames. A stall fails by the watchdog, not by
// ctest's timeout.
TEST_F(NavigationClientTest, AnyWindowSizeStreamsWithoutStalling) {
  for (int window : {1, 2, 5, 8, 15}) {
    SCOPED_TRACE(window);
    ClientOptions options;
    options.max_unacknowledged_frames = window;
    options.reconnect_budget = std::chrono::milliseconds(2000);
    auto client = NavigationClient::Create(server_->target(), options);
    ASSERT_TRUE(client.ok());
    const std::string map_id = "window-" + std::to_string(window);
    auto map = (*client)->GetOrCreateMap(map_id, v1::MapConfig());
    ASSERT_TRUE(map.ok()) << map.status();
    auto session = (*client)->OpenSession(map_id, "robot-1", nullptr);
    ASSERT_TRUE(session.ok()) << session.status();
    constexpr int kFrames = 40;
    auto streamed = std::async(std::launch::async, [&] {
      for (int i = 1; i <= kFrames; ++i) {
        absl::Status s = (*session)->Send(
            testing::ConstantDescriptorFrame(i, map->descriptor_fingerprint(), 1.0f));
        if (!s.ok()) return s;
      }
      return (*session)->Finish();
    });
    if (streamed.wait_for(std::chrono::seconds(60)) != std::future_status::ready) {
      server_->KillAndWait(SIGKILL);  // Send then gives up after its reconnect budget
      FAIL() << "Send stalled with a window of " << window;
    }
    ASSERT_TRUE(streamed.get().ok());
    EXPECT_EQ((*session)->last_acknowledged(), static_cast<uint64_t>(kFrames));
  }
}

// Regression: with the server gone for good, Send and Finish used to wait
// forever for a channel that never became ready. They must give up once the
// reconnect budget is spent (a hang fails this test by ctest's timeout).
TEST_F(NavigationClientTest, GivesUpWhenTheServerIsGoneForGood) {
  ClientOptions options;
  options.reconnect_budget = std::chrono::milliseconds(1000);
  auto client = NavigationClient::Create(server_->target(), options);
  ASSERT_TRUE(client.ok());
  auto map = (*client)->GetOrCreateMap("bridge", v1::MapConfig());
  ASSERT_TRUE(map.ok()) << map.status();
  auto session = (*client)->OpenSession("bridge", "robot-1", nullptr);
  ASSERT_TRUE(session.ok()) << session.status();
  ASSERT_TRUE((*session)
                  ->Send(testing::ConstantDescriptorFrame(1, map->descriptor_fingerprint(), 1.0f))
                  .ok());
  server_->KillAndWait(SIGKILL);

  absl::Status status;
  for (uint64_t seq = 2; seq < 100 && status.ok(); ++seq) {
    status = (*session)->Send(
        testing::ConstantDescriptorFrame(seq, map->descriptor_fingerprint(), 1.0f));
  }
  if (status.ok()) status = (*session)->Finish();
  EXPECT_FALSE(status.ok());
  EXPECT_TRUE(absl::IsUnavailable(status)) << status;
}

}  // namespace
}  // namespace topos::client
