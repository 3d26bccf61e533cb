// SIGTERM of the real topos-server binary while a robot's Navigate stream is
// open and a watcher is attached: health goes NOT_SERVING (or the port
// closes) and the watcher ends while the robot's stream is still in its
// drain grace period, the stream then ends with a status, the process exits
// 0, and the same data directory reopens with the same map and places and
// the robot's session resumable. The test asserts that order, not how many
// milliseconds each step takes (it prints those; RELIABILITY.md quotes them).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/health_check.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;
using Clock = std::chrono::steady_clock;

// The robot's open stream ends when this runs out; health and the watcher
// must change before that (they change at the start of the drain).
constexpr int kDrainGraceMs = 1500;

using PlaceMembers = std::map<std::string, std::vector<uint64_t>>;

PlaceMembers ListAll(topos::v1::Topos::Stub* stub, const std::string& map) {
  PlaceMembers places;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  topos::v1::ListPlacesRequest request;
  request.set_parent(map);
  request.set_page_size(1000);
  request.set_view(topos::v1::PLACE_VIEW_FULL);
  topos::v1::ListPlacesResponse response;
  const grpc::Status status = stub->ListPlaces(&context, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  for (const auto& place : response.places()) {
    auto& members = places[place.name()];
    for (const auto& member : place.members()) members.push_back(member.sequence_number());
  }
  return places;
}

class SigtermDrainTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (access(ServerBinaryPath().c_str(), X_OK) != 0) {
      GTEST_SKIP() << ServerBinaryPath() << " is not built; build the topos-server target";
    }
  }
  std::unique_ptr<ServerProcess> StartServer(const std::string& data_dir) {
    auto server = ServerProcess::Start(
        ServerBinaryPath(), data_dir,
        {"--worker-threads", "2", "--drain-grace-ms", std::to_string(kDrainGraceMs)});
    EXPECT_TRUE(server.ok()) << server.status();
    return server.ok() ? *std::move(server) : nullptr;
  }
};

TEST_F(SigtermDrainTest, SigtermDrainsStreamsExitsZeroAndLosesNothingAcknowledged) {
  ScratchDir dir;
  const std::string data_dir = (dir.path() / "db").string();
  auto server = StartServer(data_dir);
  ASSERT_NE(server, nullptr);
  auto stub = Connect(server->port());
  // The coherency detector cuts SyntheticRun's places at its transitions,
  // which this test counts on; the view-change detector (the map default)
  // decides 2 change_window - 1 frames late and tiles the transitions.
  topos::v1::MapConfig config;
  config.mutable_detector()->set_segmentation(topos::v1::SEGMENTATION_COHERENCY);
  const topos::v1::Map map = CreateTestMap(stub.get(), "drained", config);
  // Two places and the start of a third: the third is open at the SIGTERM.
  const auto all = SyntheticRun({0, 1, 2}, 20, 6, map.descriptor_fingerprint());
  const std::vector<topos::v1::Frame> sent(all.begin(), all.begin() + 60);

  // The watcher.
  grpc::ClientContext watch_context;
  watch_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  topos::v1::WatchMapRequest watch_request;
  watch_request.set_map(map.name());
  auto watcher = stub->WatchMap(&watch_context, watch_request);
  watcher->WaitForInitialMetadata();
  // Each step after the SIGTERM takes the next ticket: the order they
  // happened in, whatever the host's load.
  std::atomic<int> next_ticket{0};
  std::atomic<int> watch_ended_ticket{-1};
  grpc::Status watch_status;
  Clock::time_point watch_ended;
  std::thread watch_thread([&] {
    NavigateEvent event;
    while (watcher->Read(&event)) {
    }
    watch_status = watcher->Finish();
    watch_ended = Clock::now();
    watch_ended_ticket = next_ticket++;
  });

  // The robot: sends its frames, keeps the stream open.
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto stream = stub->Navigate(&context);
  topos::v1::NavigateRequest open;
  *open.mutable_open() = OpenFor(map.name(), "robot-t");
  ASSERT_TRUE(stream->Write(open));
  for (const auto& frame : sent) {
    topos::v1::NavigateRequest request;
    *request.mutable_frame() = frame;
    ASSERT_TRUE(stream->Write(request));
  }
  std::string token;
  uint64_t last_ack = 0;
  std::vector<std::string> learned;
  NavigateEvent event;
  while (stream->Read(&event)) {
    if (event.has_session_opened()) token = event.session_opened().resume_token();
    if (event.has_acknowledgement()) last_ack = event.acknowledgement().sequence_number();
    if (event.has_place_learned()) learned.push_back(event.place_learned().place());
    if (event.has_frame_result() && event.frame_result().sequence_number() == sent.size()) break;
  }
  ASSERT_FALSE(token.empty());
  ASSERT_EQ(learned.size(), 2u);
  const PlaceMembers places_before = ListAll(stub.get(), map.name());
  ASSERT_EQ(places_before.size(), 2u);
  ASSERT_EQ(HealthStatus(server->port(), std::chrono::milliseconds(500)), "SERVING");
  std::atomic<int> stream_ended_ticket{-1};
  grpc::Status stream_status;
  Clock::time_point stream_ended;
  std::thread robot_thread([&] {
    NavigateEvent more;
    while (stream->Read(&more)) {
      if (more.has_acknowledgement()) last_ack = more.acknowledgement().sequence_number();
    }
    stream_status = stream->Finish();
    stream_ended = Clock::now();
    stream_ended_ticket = next_ticket++;
  });

  const Clock::time_point term_at = Clock::now();
  server->Signal(SIGTERM);
  // Polls until health is anything but SERVING; the 60 s only guards
  // against a hang.
  std::string health = "SERVING";
  while (health == "SERVING" && Clock::now() - term_at < std::chrono::seconds(60)) {
    health = HealthStatus(server->port(), std::chrono::milliseconds(500));
  }
  const int health_ticket = next_ticket++;
  const auto health_after = Clock::now() - term_at;
  EXPECT_NE(health, "SERVING");

  const int wait_status = server->WaitForExit(kDrainGraceMs + 60000);
  const auto exited_after = Clock::now() - term_at;
  ASSERT_NE(wait_status, -1) << "the server did not exit";
  EXPECT_TRUE(WIFEXITED(wait_status) && WEXITSTATUS(wait_status) == 0) << wait_status;
  robot_thread.join();
  watch_thread.join();
  // The watcher is ended at the start of the drain, and health stops
  // saying SERVING then too; the robot's stream gets the grace period and
  // then a status, so it ends after both.
  EXPECT_EQ(watch_status.error_code(), grpc::StatusCode::UNAVAILABLE)
      << watch_status.error_message();
  EXPECT_FALSE(stream_status.ok());
  EXPECT_LT(watch_ended_ticket.load(), stream_ended_ticket.load())
      << "the watcher outlived the robot's stream: it waited for the grace period";
  EXPECT_LT(health_ticket, stream_ended_ticket.load())
      << "health still SERVING when the drain's grace period ended";
  std::printf(
      "after SIGTERM: health '%s' after %lld ms, watcher %d after %lld ms, stream %d "
      "('%s') after %lld ms, exit after %lld ms\n",
      health.c_str(),
      static_cast<long long>(
          std::chrono::duration_cast<std::chrono::milliseconds>(health_after).count()),
      watch_status.error_code(),
      static_cast<long long>(
          std::chrono::duration_cast<std::chrono::milliseconds>(watch_ended - term_at).count()),
      stream_status.error_code(), stream_status.error_message().c_str(),
      static_cast<long long>(
          std::chrono::duration_cast<std::chrono::milliseconds>(stream_ended - term_at).count()),
      static_cast<long long>(
          std::chrono::duration_cast<std::chrono::milliseconds>(exited_after).count()));

  // Reopen the same directory: the same map, the same places, every frame
  // sent stored (the drain stored the session), and the session resumes.
  server = StartServer(data_dir);
  ASSERT_NE(server, nullptr);
  stub = Connect(server->port());
  EXPECT_EQ(ListAll(stub.get(), map.name()), places_before);
  {
    grpc::ClientContext get_context;
    topos::v1::GetMapRequest request;
    request.set_name(map.name());
    topos::v1::Map reopened;
    ASSERT_TRUE(stub->GetMap(&get_context, request, &reopened).ok());
    EXPECT_EQ(reopened.place_count(), 2);
    EXPECT_EQ(reopened.frame_count(), static_cast<int64_t>(sent.size()));
  }
  topos::v1::OpenSession resume = OpenFor(map.name(), "robot-t");
  resume.set_resume_token(token);
  const std::vector<topos::v1::Frame> rest(all.begin() + sent.size(), all.end());
  SessionResult resumed =
      RunSessionRetryingAborted(stub.get(), resume, rest, std::chrono::seconds(20));
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  const auto& opened = resumed.events.front().session_opened();
  EXPECT_TRUE(opened.resumed());
  EXPECT_GE(opened.last_processed_sequence_number(), last_ack);
  EXPECT_EQ(opened.last_processed_sequence_number(), sent.size()) << "the drain stored them all";
  // The third place, 8 of its 20 frames streamed before the SIGTERM, is one
  // place: the drain kept the open place for the resume. (A failed read
  // during the drain used to be taken for the robot's half-close, which
  // closed the 8-frame place and discarded it as too short.)
  EXPECT_EQ(resumed.Count(NavigateEvent::kPlaceDetected), 1);
  EXPECT_EQ(ListAll(stub.get(), map.name()).size(), 3u);
}

}  // namespace
}  // namespace topos::testing
