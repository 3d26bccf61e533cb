// Navigate streams that never send their header, or go idle, over real
// loopback gRPC: they are bounded (max_unopened_streams), end at their
// deadlines (open_session_timeout, idle_session_timeout) with
// DEADLINE_EXCEEDED, and never lock a robot out; an idle session is stored
// and resumes where it stopped.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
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
using topos::v1::NavigateRequest;

// A Navigate stream that sends nothing; its reader thread records how it
// ended.
class SilentStream {
 public:
  SilentStream(topos::v1::Topos::Stub* stub, std::mutex* mu, std::condition_variable* ended)
      : mu_(mu), ended_cv_(ended) {
    context_.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    stream_ = stub->Navigate(&context_);
    reader_ = std::thread([this] {
      NavigateEvent event;
      while (stream_->Read(&event)) {
      }
      grpc::Status status = stream_->Finish();
      std::lock_guard<std::mutex> lock(*mu_);
      status_ = status;
      done_ = true;
      ended_cv_->notify_all();
    });
  }
  ~SilentStream() {
    context_.TryCancel();
    reader_.join();
  }
  void Cancel() { context_.TryCancel(); }
  // Under *mu.
  bool done() const { return done_; }
  const grpc::Status& status() const { return status_; }

 private:
  std::mutex* mu_;
  std::condition_variable* ended_cv_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<NavigateRequest, NavigateEvent>> stream_;
  std::thread reader_;
  bool done_ = false;
  grpc::Status status_;
};

// Each test starts its server with the limits it is about.
class StreamDeadlinesTest : public LoopbackServerTest {
 protected:
  void SetUp() override {}
  void StartWithLimits(const server::ServiceLimits& limits_in) {
    server::ServerOptions options = LoopbackOptions(data_dir());
    const int max_message_bytes = options.limits.max_message_bytes;
    options.limits = limits_in;
    options.limits.max_message_bytes = max_message_bytes;
    options.limits.session.checkpoint_interval = 4;
    options.limits.max_image_pixels = 4 << 20;
    ASSERT_NO_FATAL_FAILURE(StartServer(options));
    map_ = CreateTestMap(stub_.get(), "deadlines");
  }

  topos::v1::Map map_;
};

TEST_F(StreamDeadlinesTest, HeaderlessStreamsDoNotLockOutARobot) {
  server::ServiceLimits limits;
  limits.max_streams = 12;
  limits.max_unopened_streams = 4;
  limits.open_session_timeout = absl::Minutes(5);  // held for the whole test
  ASSERT_NO_FATAL_FAILURE(StartWithLimits(limits));

  // An attacker's connection opens 12 streams and sends nothing on any.
  grpc::ChannelArguments own_connection;
  own_connection.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  auto attacker = topos::v1::Topos::NewStub(
      grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(server_->port()),
                                grpc::InsecureChannelCredentials(), own_connection));
  std::mutex mu;
  std::condition_variable ended;
  std::vector<std::unique_ptr<SilentStream>> silent;
  for (int i = 0; i < 12; ++i) {
    silent.push_back(std::make_unique<SilentStream>(attacker.get(), &mu, &ended));
  }
  // 8 are refused at once; 4 stay open, waiting for a header.
  {
    std::unique_lock<std::mutex> lock(mu);
    auto refused = [&] {
      int n = 0;
      for (const auto& s : silent) n += s->done();
      return n;
    };
    ASSERT_TRUE(ended.wait_for(lock, std::chrono::seconds(60), [&] { return refused() >= 8; }));
    EXPECT_EQ(refused(), 8);
    for (const auto& s : silent) {
      if (!s->done()) continue;
      EXPECT_EQ(s->status().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
      EXPECT_NE(s->status().error_message().find("max_unopened_streams"), std::string::npos)
          << s->status().error_message();
    }
  }

  // Robots still get streams: two at once, each a whole run.
  const auto frames = SyntheticRun({0, 1}, 20, 6, map_.descriptor_fingerprint());
  SessionResult a, b;
  std::thread ta([&] { a = RunSession(stub_.get(), OpenFor(map_.name(), "robot-a"), frames); });
  std::thread tb([&] { b = RunSession(stub_.get(), OpenFor(map_.name(), "robot-b"), frames); });
  ta.join();
  tb.join();
  for (const SessionResult* r : {&a, &b}) {
    EXPECT_TRUE(r->status.ok()) << r->status.error_message();
    EXPECT_EQ(r->Count(NavigateEvent::kSessionOpened), 1);
    EXPECT_EQ(r->Count(NavigateEvent::kFrameResult), static_cast<int>(frames.size()));
    EXPECT_GE(r->Count(NavigateEvent::kPlaceDetected), 1);
  }
  {
    std::lock_guard<std::mutex> lock(mu);
    int open = 0;
    for (const auto& s : silent) open += !s->done();
    EXPECT_EQ(open, 4) << "the held header-less streams are still open";
  }
}

TEST_F(StreamDeadlinesTest, AStreamWithoutOpenEndsAtTheOpenDeadline) {
  server::ServiceLimits limits;
  limits.max_unopened_streams = 1;
  limits.open_session_timeout = absl::Milliseconds(300);
  ASSERT_NO_FATAL_FAILURE(StartWithLimits(limits));

  std::mutex mu;
  std::condition_variable ended;
  // One after the other: the first one's slot is released at its deadline.
  for (int i = 0; i < 2; ++i) {
    SilentStream silent(stub_.get(), &mu, &ended);
    std::unique_lock<std::mutex> lock(mu);
    ASSERT_TRUE(ended.wait_for(lock, std::chrono::seconds(60), [&] { return silent.done(); }));
    EXPECT_EQ(silent.status().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED)
        << silent.status().error_message();
    EXPECT_NE(silent.status().error_message().find("`open`"), std::string::npos)
        << silent.status().error_message();
  }
  // A robot that opens in time is not affected by the deadline.
  const auto frames = SyntheticRun({0}, 20, 6, map_.descriptor_fingerprint());
  SessionResult run = RunSession(stub_.get(), OpenFor(map_.name(), "robot"), frames);
  EXPECT_TRUE(run.status.ok()) << run.status.error_message();
  EXPECT_EQ(run.Count(NavigateEvent::kFrameResult), static_cast<int>(frames.size()));
}

TEST_F(StreamDeadlinesTest, AnIdleSessionEndsStoredAndResumes) {
  server::ServiceLimits limits;
  limits.idle_session_timeout = absl::Seconds(2);
  ASSERT_NO_FATAL_FAILURE(StartWithLimits(limits));

  // Place 0, a transition, then half of place 1: the robot stops mid-place.
  const auto all = SyntheticRun({0, 1}, 20, 6, map_.descriptor_fingerprint());
  const size_t stop = 36;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  auto stream = stub_->Navigate(&context);
  NavigateRequest open;
  *open.mutable_open() = OpenFor(map_.name(), "robot");
  ASSERT_TRUE(stream->Write(open));
  for (size_t i = 0; i < stop; ++i) {
    NavigateRequest request;
    *request.mutable_frame() = all[i];
    ASSERT_TRUE(stream->Write(request));
  }
  std::string token;
  std::vector<std::string> learned;
  NavigateEvent event;
  while (stream->Read(&event)) {  // until the server ends the idle stream
    if (event.has_session_opened()) token = event.session_opened().resume_token();
    if (event.has_place_learned()) learned.push_back(event.place_learned().place());
  }
  const grpc::Status idle = stream->Finish();
  EXPECT_EQ(idle.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << idle.error_message();
  EXPECT_NE(idle.error_message().find("idle_session_timeout_ms"), std::string::npos)
      << idle.error_message();
  ASSERT_FALSE(token.empty());

  // Resumed with its token, the session is where it stopped: the open place
  // closes with the frames from before the idle end.
  topos::v1::OpenSession resume = OpenFor(map_.name(), "robot");
  resume.set_resume_token(token);
  const std::vector<topos::v1::Frame> rest(all.begin() + stop, all.end());
  SessionResult resumed =
      RunSessionRetryingAborted(stub_.get(), resume, rest, std::chrono::seconds(30));
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  ASSERT_FALSE(resumed.events.empty());
  ASSERT_TRUE(resumed.events[0].has_session_opened());
  EXPECT_TRUE(resumed.events[0].session_opened().resumed());
  EXPECT_EQ(resumed.events[0].session_opened().last_processed_sequence_number(), stop);
  bool closed_open_place = false;
  for (const auto& e : resumed.events) {
    if (e.has_place_detected() && e.place_detected().first_sequence_number() <= stop) {
      closed_open_place = true;
    }
  }
  EXPECT_TRUE(closed_open_place) << "the place open at the idle end continued after the resume";
}

}  // namespace
}  // namespace topos::testing
