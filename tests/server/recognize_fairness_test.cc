// Long Recognize calls (issue 12): two calls of many camera frames once held
// the whole worker pool, so robots' streams and every other RPC waited for
// them, and the server finished them although their deadlines had long
// passed. Now a call stops at its deadline, and queries run on their own
// threads (half the workers), so streams go on beside them.
#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

constexpr int kQueryFrames = 200;

// A Recognize request of `frames` camera frames: one 320x240 JPEG, sent
// again and again (each is decoded and described), of noise or, `smooth`,
// of a blurred pattern (a tenth of the bytes).
topos::v1::RecognizeRequest HeavyQuery(const std::string& map, int frames, bool smooth) {
  cv::Mat image(240, 320, CV_8UC3);
  cv::randu(image, 0, 255);
  if (smooth) cv::GaussianBlur(image, image, cv::Size(0, 0), 6);
  std::vector<uint8_t> jpeg;
  EXPECT_TRUE(cv::imencode(".jpg", image, jpeg));
  topos::v1::RecognizeRequest request;
  request.set_map(map);
  for (int i = 0; i < frames; ++i) {
    auto* frame = request.add_frames();
    frame->set_sequence_number(i + 1);
    frame->mutable_encoded_image()->set_data(jpeg.data(), jpeg.size());
    frame->mutable_encoded_image()->set_width(320);
    frame->mutable_encoded_image()->set_height(240);
  }
  return request;
}

// Samples of a histogram series whose labels include every pair in `labels`.
uint64_t HistogramCount(server::ToposServer& server, const std::string& family,
                        const std::vector<std::pair<std::string, std::string>>& labels) {
  uint64_t count = 0;
  for (const auto& collected : server.metrics().registry()->Collect()) {
    if (collected.name != family) continue;
    for (const auto& metric : collected.metric) {
      size_t matched = 0;
      for (const auto& label : metric.label) {
        for (const auto& [name, value] : labels) matched += label.name == name && label.value == value;
      }
      if (matched == labels.size()) count += metric.histogram.sample_count;
    }
  }
  return count;
}

class RecognizeFairnessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server::ServerOptions options = LoopbackOptions((dir_.path() / "db").string());
    options.max_message_bytes = 64 << 20;
    options.worker_threads = 2;
    auto server = server::ToposServer::Start(options);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    // The queries are ~18 MB: above the client's default send limit.
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(-1);
    stub_ = topos::v1::Topos::NewStub(grpc::CreateCustomChannel(
        "127.0.0.1:" + std::to_string(server_->port()), grpc::InsecureChannelCredentials(), args));
    map_ = CreateTestMap(stub_.get(), "queried");
    const SessionResult walk = RunSession(stub_.get(), OpenFor(map_.name(), "robot-w"),
                                          SyntheticRun({0, 1, 2, 3}, 20, 6,
                                                       map_.descriptor_fingerprint()));
    ASSERT_TRUE(walk.status.ok()) << walk.status.error_message();
  }

  ScratchDir dir_;
  std::unique_ptr<server::ToposServer> server_;
  std::unique_ptr<topos::v1::Topos::Stub> stub_;
  topos::v1::Map map_;
};

// Waits (bounded) until the server has finished one more Recognize call
// than `before`.
void AwaitRecognizeEnd(server::ToposServer& server, uint64_t before) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (HistogramCount(server, "topos_rpc_duration_seconds", {{"method", "Recognize"}}) <= before &&
         std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

uint64_t Decoded(server::ToposServer& server) {
  return HistogramCount(server, "topos_stage_duration_seconds", {{"stage", "decode"}});
}

TEST_F(RecognizeFairnessTest, ACancelledCallStopsWorking) {
  const topos::v1::RecognizeRequest request = HeavyQuery(map_.name(), kQueryFrames, false);
  const uint64_t decoded_before = Decoded(*server_);
  grpc::ClientContext context;
  grpc::Status status;
  std::thread call([&] {
    topos::v1::RecognizeResponse response;
    status = stub_->Recognize(&context, request, &response);
  });
  // Cancel once the server is at work on it.
  const auto started = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (Decoded(*server_) == decoded_before && std::chrono::steady_clock::now() < started) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  context.TryCancel();
  call.join();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::CANCELLED) << status.error_message();
  AwaitRecognizeEnd(*server_, 0);
  EXPECT_EQ(HistogramCount(*server_, "topos_rpc_duration_seconds",
                           {{"method", "Recognize"}, {"code", "CANCELLED"}}),
            1u);
  const uint64_t decoded = Decoded(*server_) - decoded_before;
  std::printf("frames decoded for the cancelled call: %llu of %d\n",
              static_cast<unsigned long long>(decoded), kQueryFrames);
  EXPECT_LT(decoded, static_cast<uint64_t>(kQueryFrames));
}

TEST_F(RecognizeFairnessTest, ACallStopsWorkingAtItsDeadline) {
  // The most frames a call may carry, cheap to send (smooth images) and
  // each far more than 0.3 ms of work, so 1000 of them outlast a 300 ms
  // deadline on any host (with 2 s, a quiet host answered them all in time).
  constexpr int kFrames = 1000;
  const topos::v1::RecognizeRequest request = HeavyQuery(map_.name(), kFrames, true);
  const uint64_t decoded_before = Decoded(*server_);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(300));
  topos::v1::RecognizeResponse response;
  const grpc::Status status = stub_->Recognize(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << status.error_message();
  // The server's own end of the call: it gives up, with DEADLINE_EXCEEDED
  // or, when the client's cancel at its deadline arrives before the
  // server's own deadline (which counts from the request's arrival),
  // CANCELLED. It used to decode every frame and answer OK to nobody.
  AwaitRecognizeEnd(*server_, 0);
  EXPECT_EQ(HistogramCount(*server_, "topos_rpc_duration_seconds",
                           {{"method", "Recognize"}, {"code", "DEADLINE_EXCEEDED"}}) +
                HistogramCount(*server_, "topos_rpc_duration_seconds",
                               {{"method", "Recognize"}, {"code", "CANCELLED"}}),
            1u);
  const uint64_t decoded = Decoded(*server_) - decoded_before;
  std::printf("frames decoded for the expired call: %llu of %d\n",
              static_cast<unsigned long long>(decoded), kFrames);
  EXPECT_LT(decoded, static_cast<uint64_t>(kFrames));
}

TEST_F(RecognizeFairnessTest, StreamsAndOtherCallsFinishBeforeTwoLongQueries) {
  const topos::v1::RecognizeRequest request = HeavyQuery(map_.name(), kQueryFrames, false);
  std::atomic<int> finished{0};
  std::vector<int> query_rank(2, 0);
  std::vector<std::thread> queries;
  for (int q = 0; q < 2; ++q) {
    queries.emplace_back([&, q] {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
      topos::v1::RecognizeResponse response;
      const grpc::Status status = stub_->Recognize(&context, request, &response);
      EXPECT_TRUE(status.ok()) << status.error_message();
      query_rank[q] = ++finished;
    });
  }
  // Let both queries reach the server before the robot and GetMap start.
  const auto started = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (Decoded(*server_) < 2 &&
         std::chrono::steady_clock::now() < started) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const SessionResult robot = RunSession(
      stub_.get(), OpenFor(map_.name(), "robot-s"),
      SyntheticRun({4, 5}, 20, 5, map_.descriptor_fingerprint()));
  ASSERT_TRUE(robot.status.ok()) << robot.status.error_message();
  const int robot_rank = ++finished;
  {
    grpc::ClientContext context;
    topos::v1::GetMapRequest get;
    get.set_name(map_.name());
    topos::v1::Map map;
    ASSERT_TRUE(stub_->GetMap(&context, get, &map).ok());
  }
  const int get_rank = ++finished;
  for (std::thread& query : queries) query.join();
  std::printf("finish order: robot %d, GetMap %d, queries %d and %d\n", robot_rank, get_rank,
              query_rank[0], query_rank[1]);
  EXPECT_EQ(robot.Count(topos::v1::NavigateEvent::kFrameResult), 50);
  // The robot and GetMap did not wait for both queries.
  EXPECT_LT(robot_rank, std::max(query_rank[0], query_rank[1]));
  EXPECT_LT(get_rank, std::max(query_rank[0], query_rank[1]));
}

}  // namespace
}  // namespace topos::testing
