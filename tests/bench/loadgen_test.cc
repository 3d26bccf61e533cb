// The load generator's logic against a real spawned topos-server: every
// frame sent gets its FrameResult, on per-stream and shared maps, and the
// in-process pipeline and /proc readings give plausible figures.
#include <unistd.h>

#include <memory>
#include <string>
#include <vector>

#include "bench/lib/load_generator.h"
#include "bench/lib/spawned_server.h"
#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/support/test_data.h"

namespace topos::bench {
namespace {

using ::topos::testing::ScratchDir;
using ::topos::testing::ServerBinaryPath;

std::vector<std::string> SmallFrames() {
  // Synthetic frames (no data needed), small so rendering and the server's
  // work stay well under a second.
  absl::StatusOr<std::vector<std::string>> jpegs = LoadFrames("", 10, 320, 240, nullptr);
  EXPECT_TRUE(jpegs.ok()) << jpegs.status();
  return jpegs.ok() ? *jpegs : std::vector<std::string>();
}

// A real topos-server (--worker-threads 2) in a scratch directory, and the
// frames to send it.
class LoadgenTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (::access(ServerBinaryPath().c_str(), X_OK) != 0) {
      GTEST_SKIP() << ServerBinaryPath() << " is not built; build the topos-server target";
    }
    auto server =
        SpawnedServer::Start(ServerBinaryPath(), dir_.path().string(), {"--worker-threads", "2"});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    jpegs_ = SmallFrames();
    ASSERT_FALSE(jpegs_.empty());
  }

  ScratchDir dir_;
  std::unique_ptr<SpawnedServer> server_;
  std::vector<std::string> jpegs_;
};

TEST_F(LoadgenTest, EveryFrameOfTwoStreamsGetsAResult) {
  absl::StatusOr<ProcessUsage> before = ReadProcessUsage(server_->pid());
  ASSERT_TRUE(before.ok()) << before.status();
  for (bool shared : {false, true}) {
    LoadOptions options;
    options.target = server_->target();
    options.streams = 2;
    options.frames_per_stream = 20;
    options.duration_s = 60;
    options.shared_map = shared;
    options.map_prefix = shared ? "smoke-shared" : "smoke";
    absl::StatusOr<LoadResult> result = RunLoad(options, jpegs_);
    ASSERT_TRUE(result.ok()) << result.status();
    EXPECT_EQ(result->failed_streams, 0) << result->first_failure;
    EXPECT_EQ(result->frames_sent, 40);
    EXPECT_EQ(result->frame_results, 40);
    EXPECT_EQ(result->frame_errors, 0);
    EXPECT_GT(result->frames_per_s, 0.0);
    EXPECT_GT(result->latency_p50_ms, 0.0);
    EXPECT_GE(result->latency_p99_ms, result->latency_p50_ms);
  }
  absl::StatusOr<ProcessUsage> after = ReadProcessUsage(server_->pid());
  ASSERT_TRUE(after.ok()) << after.status();
  EXPECT_GT(after->cpu_s, before->cpu_s);  // 80 frames described
  EXPECT_GT(after->peak_rss_kb, 0);
  EXPECT_GE(after->peak_rss_kb, after->rss_kb);
}

TEST_F(LoadgenTest, PacedStreamsSendAtTheirRateAndEveryFrameGetsAResult) {
  LoadOptions options;
  options.target = server_->target();
  options.streams = 3;
  options.frames_per_stream = 8;
  options.duration_s = 60;
  options.fps = 20.0;
  options.map_prefix = "paced";
  absl::StatusOr<LoadResult> result = RunLoad(options, jpegs_);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->failed_streams, 0) << result->first_failure;
  EXPECT_EQ(result->frames_sent, 24);
  EXPECT_EQ(result->frame_results, 24);
  EXPECT_EQ(result->frame_errors, 0);
  // Pacing, not speed: the last robot's last frame is not due before
  // (2/3 + 7) periods of 50 ms have passed.
  EXPECT_GE(result->wall_s, (7.0 + 2.0 / 3.0) / 20.0);
  EXPECT_GT(result->latency_p50_ms, 0.0);
  EXPECT_GE(result->latency_p99_ms, result->latency_p50_ms);
  EXPECT_GE(result->latency_max_ms, result->latency_p99_ms);
  EXPECT_LE(result->late_frames, result->frames_sent);
}

TEST_F(LoadgenTest, ExistingMapIsAClearError) {
  LoadOptions options;
  options.target = server_->target();
  options.frames_per_stream = 2;
  options.map_prefix = "twice";
  ASSERT_TRUE(RunLoad(options, jpegs_).ok());
  absl::StatusOr<LoadResult> again = RunLoad(options, jpegs_);
  EXPECT_FALSE(again.ok());
  EXPECT_NE(again.status().message().find("twice-0"), std::string::npos) << again.status();
}

TEST(LoadOptionsTest, RejectsNonLoopbackAndUnboundedRuns) {
  LoadOptions options;
  options.target = "10.0.0.1:50051";
  EXPECT_NE(options.Validate().message().find("target"), std::string::npos);
  options.target = "127.0.0.1:50051";
  EXPECT_TRUE(options.Validate().ok());
  options.frames_per_stream = 0;
  EXPECT_NE(options.Validate().message().find("frames_per_stream"), std::string::npos);
  options.frames_per_stream = 10;
  options.duration_s = 0;
  EXPECT_NE(options.Validate().message().find("duration_s"), std::string::npos);
  options.duration_s = 10;
  options.fps = -1.0;
  EXPECT_NE(options.Validate().message().find("fps"), std::string::npos);
  options.fps = 10.0;
  EXPECT_TRUE(options.Validate().ok());
  options.duration_s = 0;
  EXPECT_FALSE(RunLoad(options, {"x"}).ok());
}

TEST(InProcessPipelineTest, CountsFramesAndRejectsGarbage) {
  const std::vector<std::string> jpegs = SmallFrames();
  ASSERT_FALSE(jpegs.empty());
  absl::StatusOr<PipelineResult> result = RunInProcessPipeline(jpegs, 2, 3, 4, 60);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->frames, 12);
  EXPECT_GT(result->frames_per_s, 0.0);
  EXPECT_FALSE(RunInProcessPipeline({"not a jpeg"}, 1, 1, 1, 10).ok());
  EXPECT_FALSE(RunInProcessPipeline(jpegs, 0, 1, 1, 10).ok());
}

TEST(ProcessUsageTest, ReadsThisProcessAndRejectsBadPid) {
  absl::StatusOr<ProcessUsage> self = ReadProcessUsage(::getpid());
  ASSERT_TRUE(self.ok()) << self.status();
  EXPECT_GT(self->rss_kb, 0);
  EXPECT_FALSE(ReadProcessUsage(0).ok());
}

}  // namespace
}  // namespace topos::bench
