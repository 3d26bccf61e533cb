// WatchMap over real loopback gRPC and a real RocksDB: the watch is live once
// its initial metadata arrives, frame results reach only the watchers that
// asked for them, and a watch ends with a status when its map is deleted or
// the server drains.
#include <chrono>
#include <functional>
#include <memory>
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

// One WatchMap call, read on its own thread until `done` says so or the
// call ends.
class Watch {
 public:
  Watch(topos::v1::Topos::Stub* stub, const std::string& map, bool include_frame_results,
        std::function<bool(const std::vector<NavigateEvent>&)> done) {
    context_.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    topos::v1::WatchMapRequest request;
    request.set_map(map);
    request.set_include_frame_results(include_frame_results);
    reader_ = stub->WatchMap(&context_, request);
    // The server sends the initial metadata once the watch is registered.
    reader_->WaitForInitialMetadata();
    thread_ = std::thread([this, done = std::move(done)] {
      NavigateEvent event;
      while (reader_->Read(&event)) {
        events_.push_back(event);
        if (done && done(events_)) {
          context_.TryCancel();
          break;
        }
      }
      status_ = reader_->Finish();
    });
  }
  ~Watch() {
    context_.TryCancel();
    if (thread_.joinable()) thread_.join();
  }

  // Waits for the reading thread; afterwards events() and status() are final.
  void Join() { thread_.join(); }
  const std::vector<NavigateEvent>& events() const { return events_; }
  const grpc::Status& status() const { return status_; }
  int Count(NavigateEvent::EventCase kind) const {
    int count = 0;
    for (const auto& event : events_) count += event.event_case() == kind;
    return count;
  }

 private:
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReader<NavigateEvent>> reader_;
  std::thread thread_;
  std::vector<NavigateEvent> events_;
  grpc::Status status_;
};

class WatchMapTest : public LoopbackServerTest {
 protected:
  void Start(int drain_grace_ms) {
    server::ServerOptions options = LoopbackOptions(data_dir());
    options.drain_grace_ms = drain_grace_ms;
    StartServer(options);
  }
  void SetUp() override { Start(500); }

  grpc::Status DeleteMap(const std::string& name) {
    grpc::ClientContext context;
    topos::v1::DeleteMapRequest request;
    request.set_name(name);
    topos::v1::DeleteMapResponse response;
    return stub_->DeleteMap(&context, request, &response);
  }
};

int CountIn(const std::vector<NavigateEvent>& events, NavigateEvent::EventCase kind) {
  int count = 0;
  for (const auto& event : events) count += event.event_case() == kind;
  return count;
}

TEST_F(WatchMapTest, FrameResultsReachOnlyTheWatchersThatAskForThem) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "frames");
  std::vector<topos::v1::Frame> frames = SyntheticRun({0, 1}, 20, 6, map.descriptor_fingerprint());
  topos::v1::Frame bad;
  bad.set_sequence_number(frames.size() + 1);
  frames.push_back(bad);  // no content: one FrameError
  const int results = static_cast<int>(frames.size()) - 1;
  // Both places close by the end of the stream (the last at the half-close).
  auto all_places = [](const std::vector<NavigateEvent>& events) {
    return CountIn(events, NavigateEvent::kPlaceLearned) == 2;
  };
  Watch with_frames(stub_.get(), map.name(), /*include_frame_results=*/true, all_places);
  Watch places_only(stub_.get(), map.name(), /*include_frame_results=*/false, all_places);

  SessionResult run = RunSession(stub_.get(), OpenFor(map.name(), "robot-f"), frames);
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  ASSERT_EQ(run.Count(NavigateEvent::kPlaceLearned), 2);
  with_frames.Join();
  places_only.Join();

  EXPECT_EQ(with_frames.Count(NavigateEvent::kFrameResult), results);
  EXPECT_EQ(with_frames.Count(NavigateEvent::kFrameError), 1);
  EXPECT_EQ(with_frames.Count(NavigateEvent::kPlaceDetected), 2);
  for (const auto& event : with_frames.events()) {
    EXPECT_EQ(event.robot_id(), "robot-f");
    EXPECT_EQ(event.map(), map.name());
    EXPECT_FALSE(event.has_session_opened()) << "a session's resume token is private";
    EXPECT_FALSE(event.has_acknowledgement());
  }
  // The watcher saw the robot's frames in the robot's order.
  uint64_t last = 0;
  for (const auto& event : with_frames.events()) {
    if (!event.has_frame_result()) continue;
    EXPECT_GT(event.frame_result().sequence_number(), last);
    last = event.frame_result().sequence_number();
  }
  // The events of a watcher arrive in publication order and every frame was
  // published before the last PlaceLearned, so none is still on its way.
  EXPECT_EQ(places_only.Count(NavigateEvent::kFrameResult), 0);
  EXPECT_EQ(places_only.Count(NavigateEvent::kFrameError), 0);
  EXPECT_EQ(places_only.Count(NavigateEvent::kPlaceDetected), 2);
  EXPECT_EQ(places_only.Count(NavigateEvent::kPlaceLearned), 2);
}

TEST_F(WatchMapTest, DeletingTheMapEndsItsWatchersWithNotFound) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "doomed");
  const topos::v1::Map other = CreateTestMap(stub_.get(), "survivor");
  Watch doomed(stub_.get(), map.name(), true, nullptr);
  Watch survivor(stub_.get(), other.name(), false, [](const std::vector<NavigateEvent>& events) {
    return CountIn(events, NavigateEvent::kPlaceLearned) == 1;
  });

  ASSERT_TRUE(DeleteMap(map.name()).ok());
  doomed.Join();
  // NOT_FOUND, not DEADLINE_EXCEEDED: the delete ended the watch, not its
  // 30 s deadline.
  EXPECT_EQ(doomed.status().error_code(), grpc::StatusCode::NOT_FOUND)
      << doomed.status().error_message();
  EXPECT_NE(doomed.status().error_message().find("maps/doomed"), std::string::npos)
      << doomed.status().error_message();

  // Another map's watch goes on and still gets its events.
  SessionResult run = RunSession(stub_.get(), OpenFor(other.name(), "robot-s"),
                                 SyntheticRun({0}, 20, 0, other.descriptor_fingerprint()));
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  survivor.Join();
  EXPECT_EQ(survivor.Count(NavigateEvent::kPlaceLearned), 1);
  // A new watch of the deleted map is refused.
  Watch again(stub_.get(), map.name(), false, nullptr);
  again.Join();
  EXPECT_EQ(again.status().error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(WatchMapTest, DrainEndsWatchersAtOnceNotAfterTheGracePeriod) {
  server_.reset();
  // A grace period longer than the watch's 30 s deadline: had the drain
  // waited it out before ending the watch, the watch would have ended
  // DEADLINE_EXCEEDED first.
  Start(/*drain_grace_ms=*/120000);
  const topos::v1::Map map = CreateTestMap(stub_.get(), "drained");
  Watch watch(stub_.get(), map.name(), false, nullptr);
  server_->Shutdown();
  watch.Join();
  EXPECT_EQ(watch.status().error_code(), grpc::StatusCode::UNAVAILABLE)
      << watch.status().error_message();
}

}  // namespace
}  // namespace topos::testing
