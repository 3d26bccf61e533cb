// The camera side of the client library against a real server process:
// FrameFeed's queue policies while the server is frozen (SIGSTOP), a stream
// that stalls and recovers, and failover over a list of addresses.
#include "client/frame_feed.h"

#include <signal.h>

#include <atomic>
#include <chrono>
#include <future>
#include <thread>

#include "client/navigation_client.h"
#include "gtest/gtest.h"
#include "tests/client/cli_fixture.h"
#include "tests/scripting/server_process.h"
#include "tests/support/descriptor_frames.h"
#include "tests/support/test_data.h"

namespace topos::client {
namespace {

class FrameFeedTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto server =
        testing::ServerProcess::Start(testing::ServerBinaryPath(), scratch_.path().string());
    if (absl::IsNotFound(server.status())) GTEST_SKIP() << "topos-server binary not built";
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
  }
  void TearDown() override {
    if (server_ != nullptr) server_->Signal(SIGCONT);
  }

  // A client with a small window, a map, and a session on it.
  std::unique_ptr<NavigateStream> OpenStream(const std::string& map_id,
                                             ClientOptions options = {}) {
    auto client = NavigationClient::Create(server_->target(), options);
    EXPECT_TRUE(client.ok());
    client_ = std::move(*client);
    auto map = client_->GetOrCreateMap(map_id, v1::MapConfig());
    EXPECT_TRUE(map.ok()) << map.status();
    fingerprint_ = map->descriptor_fingerprint();
    auto stream = client_->OpenSession(map_id, "camera", nullptr);
    EXPECT_TRUE(stream.ok()) << stream.status();
    return std::move(*stream);
  }

  testing::ScratchDir scratch_;
  std::unique_ptr<testing::ServerProcess> server_;
  std::unique_ptr<NavigationClient> client_;
  uint64_t fingerprint_ = 0;
};

// With the server frozen, Send blocks; a kDropOldest feed keeps taking
// frames at once, keeps the newest ones and counts what it dropped. After
// the server thaws, what was kept arrives.
TEST_F(FrameFeedTest, DropOldestNeverBlocksTheCamera) {
  ClientOptions options;
  options.max_unacknowledged_frames = 4;
  auto feed =
      FrameFeed::Start(OpenStream("drop", options), {/*capacity=*/3, FeedPolicy::kDropOldest});
  ASSERT_TRUE(feed.ok());
  server_->Signal(SIGSTOP);
  constexpr int kFrames = 200;
  auto pushed = std::async(std::launch::async, [&] {
    for (int i = 1; i <= kFrames; ++i) {
      absl::Status s = (*feed)->Push(testing::ConstantDescriptorFrame(i, fingerprint_));
      if (!s.ok()) return s;
    }
    return absl::OkStatus();
  });
  // Every Push returns while the server cannot take a single frame.
  ASSERT_EQ(pushed.wait_for(std::chrono::seconds(30)), std::future_status::ready);
  ASSERT_TRUE(pushed.get().ok());
  // At most window + 1 (in Send) + capacity frames were taken; the rest dropped.
  EXPECT_GE((*feed)->dropped(), kFrames - 4 - 1 - 3);
  server_->Signal(SIGCONT);
  ASSERT_TRUE((*feed)->Close().ok());
  EXPECT_EQ((*feed)->sent() + (*feed)->dropped(), kFrames);
  // The newest frame always survives.
  EXPECT_EQ((*feed)->session().last_acknowledged(), static_cast<uint64_t>(kFrames));
}

// kBlock: Push waits while the queue is full and the server frozen, and
// goes on when it thaws; nothing is dropped.
TEST_F(FrameFeedTest, BlockWaitsForRoomAndDropsNothing) {
  ClientOptions options;
  options.max_unacknowledged_frames = 4;
  auto feed = FrameFeed::Start(OpenStream("block", options), {/*capacity=*/3, FeedPolicy::kBlock});
  ASSERT_TRUE(feed.ok());
  server_->Signal(SIGSTOP);
  constexpr int kFrames = 40;
  std::atomic<int> pushes{0};
  auto pushed = std::async(std::launch::async, [&] {
    for (int i = 1; i <= kFrames; ++i) {
      absl::Status s = (*feed)->Push(testing::ConstantDescriptorFrame(i, fingerprint_));
      if (!s.ok()) return s;
      ++pushes;
    }
    return absl::OkStatus();
  });
  // Frozen server: the pusher stops once window, Send and queue are full.
  EXPECT_EQ(pushed.wait_for(std::chrono::seconds(2)), std::future_status::timeout);
  EXPECT_LE(pushes.load(), 4 + 1 + 3);
  server_->Signal(SIGCONT);
  ASSERT_TRUE(pushed.get().ok());
  ASSERT_TRUE((*feed)->Close().ok());
  EXPECT_EQ((*feed)->dropped(), 0);
  EXPECT_EQ((*feed)->sent(), kFrames);
  EXPECT_EQ((*feed)->session().last_acknowledged(), static_cast<uint64_t>(kFrames));
}

// A server that stops answering (frozen, the TCP connection still up) is
// given up after stall_timeout; the stream reconnects once it answers again
// and every frame is acknowledged.
TEST_F(FrameFeedTest, AStalledStreamReconnects) {
  ClientOptions options;
  options.max_unacknowledged_frames = 4;
  options.stall_timeout = std::chrono::milliseconds(1000);
  options.connect_timeout = std::chrono::milliseconds(500);
  auto stream = OpenStream("stall", options);
  for (int i = 1; i <= 4; ++i)
    ASSERT_TRUE(stream->Send(testing::ConstantDescriptorFrame(i, fingerprint_)).ok());
  server_->Signal(SIGSTOP);
  std::thread thaw([this] {
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    server_->Signal(SIGCONT);
  });
  absl::Status s = absl::OkStatus();
  for (int i = 5; i <= 30 && s.ok(); ++i)
    s = stream->Send(testing::ConstantDescriptorFrame(i, fingerprint_));
  thaw.join();
  ASSERT_TRUE(s.ok()) << s;
  ASSERT_TRUE(stream->Finish().ok());
  EXPECT_GE(stream->reconnects(), 1);
  EXPECT_EQ(stream->last_acknowledged(), 30u);
}

// Unary calls and sessions skip an address that does not answer.
TEST_F(FrameFeedTest, FailsOverToTheNextAddress) {
  ClientOptions options;
  options.connect_timeout = std::chrono::milliseconds(500);
  const std::string dead = "127.0.0.1:" + std::to_string(testing::FreePort());
  auto client = NavigationClient::Create({dead, server_->target()}, options);
  ASSERT_TRUE(client.ok());
  auto map = (*client)->GetOrCreateMap("failover", v1::MapConfig());
  ASSERT_TRUE(map.ok()) << map.status();
  auto stream = (*client)->OpenSession("failover", "r", nullptr);
  ASSERT_TRUE(stream.ok()) << stream.status();
  EXPECT_EQ((*stream)->server(), server_->target());
  ASSERT_TRUE(
      (*stream)->Send(testing::ConstantDescriptorFrame(1, map->descriptor_fingerprint())).ok());
  ASSERT_TRUE((*stream)->Finish().ok());
  // Only dead addresses: UNAVAILABLE naming them.
  auto unreachable = NavigationClient::Create({dead}, options);
  auto status = (*unreachable)->GetMap("failover").status();
  EXPECT_TRUE(absl::IsUnavailable(status)) << status;
  EXPECT_NE(status.message().find(dead), std::string::npos) << status;
}

}  // namespace
}  // namespace topos::client
