// A short soak (bench/lib/soak.h) against a real spawned topos-server: 30 s
// of 6 s cycles of paced robots in maps made and deleted each cycle,
// stalled readers, and an idle robot that reconnects and resumes its
// session every cycle. Checks the outcomes — every frame answered, every
// resume resumed, every map deleted, the server's RSS sampled throughout —
// and that its peak RSS after the warm-up stays under a loose bound
// (the long run and its curve: `make soak`, RELIABILITY.md §13.10).
#include "bench/lib/soak.h"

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

TEST(RssSlopeTest, FitsTheLineThroughTheSamplesAfterTheWarmup) {
  std::vector<RssSample> samples;
  for (int t = 0; t <= 10; ++t) samples.push_back({static_cast<double>(t), 1000 + 50 * t});
  samples[0].rss_kb = 100000;  // warm-up noise, left out below
  EXPECT_NEAR(RssSlopeKbPerSecond(samples, 1.0), 50.0, 1e-9);
  EXPECT_EQ(RssSlopeKbPerSecond(samples, 10.0), 0.0);  // one sample: no line
}

TEST(RssPeakGrowthTest, ASawtoothIsFlatAndALeakIsNot) {
  std::vector<RssSample> sawtooth, leak;
  for (int t = 0; t < 90; ++t) {
    sawtooth.push_back({static_cast<double>(t), 100000 + 1000 * (t % 30)});
    leak.push_back({static_cast<double>(t), 100000 + 1000 * (t % 30) + 100 * t});
  }
  EXPECT_EQ(PeakGrowthKb(sawtooth, 0.0), 0);
  EXPECT_EQ(PeakGrowthKb(leak, 0.0), (29000 + 8900) - (29000 + 2900));
  EXPECT_EQ(PeakGrowthKb(leak, 88.0), 0);  // two samples: no thirds
}

TEST(SoakTest, ShortSoakAnswersEveryFrameResumesEveryIdleRobotAndStaysFlat) {
  if (::access(ServerBinaryPath().c_str(), X_OK) != 0) {
    GTEST_SKIP() << ServerBinaryPath() << " is not built; build the topos-server target";
  }
  ScratchDir dir;
  auto server =
      SpawnedServer::Start(ServerBinaryPath(), dir.path().string(), {"--worker-threads", "2"});
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<std::vector<std::string>> jpegs = LoadFrames("", 20, 160, 120, nullptr);
  ASSERT_TRUE(jpegs.ok()) << jpegs.status();

  SoakOptions options;
  options.target = (*server)->target();
  options.server_pid = (*server)->pid();
  options.seconds = 30;
  options.cycle_s = 6;
  options.robots = 2;
  options.fps = 5;
  options.stalled_readers = 2;
  options.stall_frame_bytes = 32 << 10;
  options.stall_hold_s = 2;
  options.idle_robots = 1;
  options.sample_s = 1;
  options.warmup_s = 12;
  options.max_growth_mib = 48;
  absl::StatusOr<SoakResult> result = RunSoak(options, *jpegs);
  ASSERT_TRUE(result.ok()) << result.status();

  EXPECT_GE(result->cycles, 3);  // 30 s of 6 s cycles, fewer on a slow machine
  EXPECT_GT(result->frames_sent, 0);
  EXPECT_EQ(result->frame_results, result->frames_sent);
  EXPECT_EQ(result->frame_errors, 0);
  EXPECT_EQ(result->failed_streams, 0) << result->first_failure;
  EXPECT_EQ(result->stalled_opened, 2 * result->cycles);
  EXPECT_EQ(result->idle_failed, 0) << result->first_failure;
  EXPECT_EQ(result->idle_resumed, result->cycles - 1);  // the first cycle opens it
  EXPECT_EQ(result->maps_not_deleted, 0);
  EXPECT_GE(result->samples.size(), 10u);
  EXPECT_TRUE(result->held) << "peak RSS growth " << result->peak_growth_mib << " MiB";
}

}  // namespace
}  // namespace topos::bench
