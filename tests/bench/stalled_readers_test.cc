// The stalled-reader memory bound of RELIABILITY.md §13.8, asserted: robots
// that send frames as fast as the server takes them and never read an event
// (bench/lib/stalled_readers.h) against a real spawned topos-server with its
// default stream window (256 KiB). Each may cost the server its frame queue
// (stream_queue_depth = 8 frames), a few frames in decode, the window and
// the stream's own state: about 1.6 MiB with 64 KiB frames. The bound below
// is 6 MiB per stream: far above that, far below the 18-22 MiB a stream cost
// with gRPC's adaptive window (what the test fails on if the window stops
// being fixed). An outcome, not a timing: the streams stay stalled until the
// RSS is read, however slow the machine.
#include "bench/lib/stalled_readers.h"

#include <unistd.h>

#include <cstdio>
#include <memory>
#include <string>

#include "bench/lib/load_generator.h"
#include "bench/lib/spawned_server.h"
#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/support/sanitizers.h"
#include "tests/support/test_data.h"

namespace topos::bench {
namespace {

using ::topos::testing::ScratchDir;
using ::topos::testing::ServerBinaryPath;

constexpr int kStreams = 16;
constexpr int kFrameBytes = 64 << 10;
constexpr int64_t kBoundPerStreamKb = 6 << 10;

TEST(StalledReadersTest, EachStalledStreamCostsTheServerABoundedAmountOfMemory) {
  if (::access(ServerBinaryPath().c_str(), X_OK) != 0) {
    GTEST_SKIP() << ServerBinaryPath() << " is not built; build the topos-server target";
  }
  if (::topos::testing::kSanitizedBuild) {
    GTEST_SKIP() << "an RSS bound measures the sanitizer's allocator (redzones, quarantine), "
                    "not the server";
  }
  ScratchDir dir;
  auto server =
      SpawnedServer::Start(ServerBinaryPath(), dir.path().string(), {"--worker-threads", "2"});
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<ProcessUsage> before = ReadProcessUsage((*server)->pid());
  ASSERT_TRUE(before.ok()) << before.status();

  StallOptions options;
  options.target = (*server)->target();
  options.streams = kStreams;
  options.frame_bytes = kFrameBytes;
  options.hold_s = 4.0;
  absl::StatusOr<ProcessUsage> stalled;
  absl::StatusOr<StallResult> result =
      RunStalledReaders(options, [&] { stalled = ReadProcessUsage((*server)->pid()); });
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_TRUE(stalled.ok()) << stalled.status();
  EXPECT_EQ(result->streams_opened, kStreams);
  EXPECT_EQ(result->ended_early, 0) << result->first_end;
  // Every stream pushed frames until the server's flow control held it:
  // more than its queue alone takes.
  EXPECT_GT(result->frames_written, int64_t{kStreams} * 8);

  const int64_t growth_kb = stalled->rss_kb - before->rss_kb;
  std::printf("server RSS %.1f -> %.1f MiB: %.2f MiB per stalled stream (bound %lld)\n",
              before->rss_kb / 1024.0, stalled->rss_kb / 1024.0, growth_kb / 1024.0 / kStreams,
              static_cast<long long>(kBoundPerStreamKb / 1024));
  EXPECT_LT(growth_kb, kStreams * kBoundPerStreamKb)
      << "server RSS " << before->rss_kb / 1024 << " -> " << stalled->rss_kb / 1024 << " MiB for "
      << kStreams << " stalled streams of " << kFrameBytes / 1024 << " KiB frames ("
      << result->frames_written << " frames handed over)";
  // Once they are cancelled, a robot that reads gets every result.
  LoadOptions load;
  load.target = (*server)->target();
  load.frames_per_stream = 5;
  absl::StatusOr<std::vector<std::string>> jpegs = LoadFrames("", 5, 160, 120, nullptr);
  ASSERT_TRUE(jpegs.ok()) << jpegs.status();
  absl::StatusOr<LoadResult> reading = RunLoad(load, *jpegs);
  ASSERT_TRUE(reading.ok()) << reading.status();
  EXPECT_EQ(reading->frame_results, 5);
}

}  // namespace
}  // namespace topos::bench
