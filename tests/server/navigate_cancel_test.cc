// A cancel is not a half-close, over real loopback gRPC: a robot whose
// stream is cancelled (ClientContext::TryCancel, RST_STREAM) in the middle
// of a place finds that place still open when it resumes; nothing is
// learned from it behind the robot's back. Also through the client
// library, whose NavigateStream destructor cancels.
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "client/navigation_client.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/loopback_server.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;
using topos::v1::NavigateRequest;

// Place 0, a transition, then the first half of place 1: the stream is cut
// after frame kCut, in the middle of place 1.
constexpr size_t kCut = 36;

class NavigateCancelTest : public LoopbackServerTest {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(LoopbackServerTest::SetUp());
    map_ = CreateTestMap(stub_.get(), "cancels");
    frames_ = SyntheticRun({0, 1}, 20, 6, map_.descriptor_fingerprint());
  }

  int64_t PlaceCount() {
    grpc::ClientContext context;
    topos::v1::GetMapRequest request;
    request.set_name(map_.name());
    topos::v1::Map map;
    const grpc::Status status = stub_->GetMap(&context, request, &map);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return map.place_count();
  }

  // Resumes `token`'s session with the frames after the cut and half-closes.
  // The robot must find the place it was in still open: the first place
  // closed after the resume starts at or before the cut. Returns the places
  // learned.
  int ResumeAndCheck(const std::string& robot, const std::string& token) {
    topos::v1::OpenSession resume = OpenFor(map_.name(), robot);
    resume.set_resume_token(token);
    const std::vector<topos::v1::Frame> rest(frames_.begin() + kCut, frames_.end());
    SessionResult resumed =
        RunSessionRetryingAborted(stub_.get(), resume, rest, std::chrono::seconds(30));
    EXPECT_TRUE(resumed.status.ok()) << resumed.status.error_message();
    if (resumed.events.empty() || !resumed.events[0].has_session_opened()) {
      ADD_FAILURE() << robot << ": no SessionOpened";
      return 0;
    }
    EXPECT_TRUE(resumed.events[0].session_opened().resumed());
    EXPECT_EQ(resumed.events[0].session_opened().last_processed_sequence_number(), kCut) << robot;
    uint64_t first = 0;
    for (const auto& e : resumed.events) {
      if (e.has_place_detected()) {
        first = e.place_detected().first_sequence_number();
        break;
      }
    }
    EXPECT_GT(first, 0u) << robot << ": no place closed after the resume";
    EXPECT_LE(first, kCut) << robot
                           << ": the place open at the cancel was closed (learned truncated)";
    int learned = 0;  // live decisions; a resume also sends the earlier ones again
    for (const auto& e : resumed.events) learned += e.has_place_learned() && !e.replayed();
    return learned;
  }

  topos::v1::Map map_;
  std::vector<topos::v1::Frame> frames_;
};

TEST_F(NavigateCancelTest, TryCancelMidPlaceKeepsThePlaceForTheResume) {
  // The bug was a race (11 of 15 resets learned the place): several rounds.
  constexpr int kRounds = 8;
  int learned_seen = 0;
  for (int round = 0; round < kRounds; ++round) {
    const std::string robot = "robot-" + std::to_string(round);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    auto stream = stub_->Navigate(&context);
    std::mutex mu;
    std::condition_variable cv;
    std::string token;
    uint64_t last_result = 0;
    std::thread reader([&] {
      NavigateEvent event;
      while (stream->Read(&event)) {
        std::lock_guard<std::mutex> lock(mu);
        if (event.has_session_opened()) token = event.session_opened().resume_token();
        if (event.has_frame_result()) last_result = event.frame_result().sequence_number();
        learned_seen += event.has_place_learned();
        cv.notify_all();
      }
    });
    NavigateRequest open;
    *open.mutable_open() = OpenFor(map_.name(), robot);
    ASSERT_TRUE(stream->Write(open));
    for (size_t i = 0; i < kCut; ++i) {
      NavigateRequest request;
      *request.mutable_frame() = frames_[i];
      ASSERT_TRUE(stream->Write(request));
    }
    {
      // Every frame processed, then the reset (RST_STREAM CANCEL).
      std::unique_lock<std::mutex> lock(mu);
      ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(60), [&] { return last_result == kCut; }));
    }
    context.TryCancel();
    reader.join();
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
    ASSERT_FALSE(token.empty());
    learned_seen += ResumeAndCheck(robot, token);
  }
  // Every place in the map was announced to its robot.
  EXPECT_EQ(PlaceCount(), learned_seen);
}

TEST_F(NavigateCancelTest, ClientLibraryDestructorKeepsThePlaceForTheResume) {
  auto client = client::NavigationClient::Create("127.0.0.1:" + std::to_string(server_->port()));
  ASSERT_TRUE(client.ok()) << client.status();
  constexpr int kRounds = 4;
  int learned_seen = 0;
  for (int round = 0; round < kRounds; ++round) {
    const std::string robot = "library-" + std::to_string(round);
    std::mutex mu;
    std::condition_variable cv;
    uint64_t last_result = 0;
    std::string token;
    {
      auto stream = (*client)->OpenSession("cancels", robot, [&](const NavigateEvent& event) {
        std::lock_guard<std::mutex> lock(mu);
        if (event.has_frame_result()) last_result = event.frame_result().sequence_number();
        learned_seen += event.has_place_learned();
        cv.notify_all();
      });
      ASSERT_TRUE(stream.ok()) << stream.status();
      for (size_t i = 0; i < kCut; ++i) ASSERT_TRUE((*stream)->Send(frames_[i]).ok());
      std::unique_lock<std::mutex> lock(mu);
      ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(60), [&] { return last_result == kCut; }));
      token = (*stream)->resume_token();
      lock.unlock();
      // Destroyed without Finish: the destructor cancels the stream.
    }
    ASSERT_FALSE(token.empty());
    learned_seen += ResumeAndCheck(robot, token);
  }
  EXPECT_EQ(PlaceCount(), learned_seen);
}

}  // namespace
}  // namespace topos::testing
