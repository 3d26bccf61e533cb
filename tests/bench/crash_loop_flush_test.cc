// SIGKILL of the real topos-server while RocksDB flushes a memtable or
// compacts (bench/lib/crash_loop.h, kill_during_background_jobs): 64 KiB
// memtables and an L0 trigger of 2 make both happen every few hundred
// frames; each kill waits for the data directory's LOG to show a job
// running, and every restart is checked as in the seeded crash loop (places
// announced, sessions resumed, frames acknowledged, --check-data-dir).
// `make stress` runs more rounds (topos-crashloop --kill-in-background-jobs).
#include <unistd.h>

#include "bench/lib/crash_loop.h"
#include "gtest/gtest.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

std::string ServerBinary() { return std::string(TOPOS_BINARY_DIR) + "/bin/topos-server"; }

TEST(CrashLoopFlushTest, KillsInsideFlushesAndCompactionsLoseNothing) {
  if (access(ServerBinary().c_str(), X_OK) != 0) GTEST_SKIP() << "topos-server not built";
  ScratchDir dir;
  bench::CrashLoopOptions options;
  options.server_binary = ServerBinary();
  options.data_dir = (dir.path() / "db").string();
  options.seed = 21;
  options.kills = 10;
  options.kill_during_background_jobs = true;
  options.server_flags = {"--worker-threads", "2", "--rocksdb-write-buffer-bytes", "65536",
                          "--rocksdb-level0-compaction-trigger", "2"};
  options.log = [](const std::string& line) { std::printf("%s\n", line.c_str()); };
  absl::StatusOr<bench::CrashLoopReport> report = bench::RunCrashLoop(options);
  ASSERT_TRUE(report.ok()) << report.status();
  std::printf("%s\n", bench::CrashLoopReportJson(*report).c_str());
  for (const std::string& violation : report->violations) ADD_FAILURE() << violation;
  EXPECT_EQ(report->kills, 10);
  EXPECT_EQ(report->restarts, 10);
  EXPECT_EQ(report->data_dir_checks, 11);
  // The knobs made RocksDB busy, and kills did land inside its jobs (how
  // many depends on the host's timing; RELIABILITY.md §13.11 has the runs).
  EXPECT_GT(report->flushes_started, report->kills);
  EXPECT_GT(report->kills_in_flush + report->kills_in_compaction, 0);
  // Real work between the kills, or it proves nothing.
  EXPECT_GT(report->sessions_resumed, 0);
  EXPECT_GT(report->resent_frames_checked, 0);
  EXPECT_GT(report->places_announced, 0);
  EXPECT_GT(report->place_checks, report->places_announced);
  EXPECT_GT(report->imports_acknowledged, 0);
}

}  // namespace
}  // namespace topos::testing
