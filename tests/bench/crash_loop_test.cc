// The seeded crash loop (bench/lib/crash_loop.h), bounded for `make test`:
// SIGKILLs of the real topos-server under five robots on three maps and an
// admin client exporting, importing and deleting maps — 20 at seeded random
// moments, then 10 inside RocksDB flushes and compactions. `make stress`
// runs both with many more kills (topos-crashloop).
#include <unistd.h>

#include "bench/lib/crash_loop.h"
#include "gtest/gtest.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

std::string ServerBinary() { return std::string(TOPOS_BINARY_DIR) + "/bin/topos-server"; }

// Runs the loop, prints its report, fails on every violation, and checks the
// kills, restarts and data-dir checks all happened.
absl::StatusOr<bench::CrashLoopReport> RunAndCheck(bench::CrashLoopOptions options) {
  options.server_binary = ServerBinary();
  options.log = [](const std::string& line) { std::printf("%s\n", line.c_str()); };
  absl::StatusOr<bench::CrashLoopReport> report = bench::RunCrashLoop(options);
  if (!report.ok()) return report;
  std::printf("%s\n", bench::CrashLoopReportJson(*report).c_str());
  for (const std::string& violation : report->violations) ADD_FAILURE() << violation;
  EXPECT_EQ(report->kills, options.kills);
  EXPECT_EQ(report->restarts, options.kills);
  EXPECT_EQ(report->data_dir_checks, options.kills + 1);
  // The loop did real work between the kills, or it proves nothing.
  EXPECT_GT(report->sessions_resumed, 0);
  EXPECT_GT(report->resent_frames_checked, 0);
  EXPECT_GT(report->places_announced, 0);
  EXPECT_GT(report->place_checks, report->places_announced);
  EXPECT_GT(report->frames_acknowledged, 0);
  EXPECT_GT(report->imports_acknowledged, 0);
  return report;
}

TEST(CrashLoopTest, TwentySeededKillsLoseNothingAcknowledgedOrAnnounced) {
  if (access(ServerBinary().c_str(), X_OK) != 0) GTEST_SKIP() << "topos-server not built";
  ScratchDir dir;
  bench::CrashLoopOptions options;
  options.data_dir = (dir.path() / "db").string();
  options.seed = 12;
  options.kills = 20;
  absl::StatusOr<bench::CrashLoopReport> report = RunAndCheck(options);
  ASSERT_TRUE(report.ok()) << report.status();
}

// 64 KiB memtables and an L0 trigger of 2 make flushes and compactions
// happen every few hundred frames; each kill waits for the data directory's
// LOG to show one running (RELIABILITY.md §13.11).
TEST(CrashLoopTest, KillsInsideFlushesAndCompactionsLoseNothing) {
  if (access(ServerBinary().c_str(), X_OK) != 0) GTEST_SKIP() << "topos-server not built";
  ScratchDir dir;
  bench::CrashLoopOptions options;
  options.data_dir = (dir.path() / "db").string();
  options.seed = 21;
  options.kills = 10;
  options.kill_during_background_jobs = true;
  options.server_flags = {"--worker-threads", "2", "--rocksdb-write-buffer-bytes", "65536",
                          "--rocksdb-level0-compaction-trigger", "2"};
  absl::StatusOr<bench::CrashLoopReport> report = RunAndCheck(options);
  ASSERT_TRUE(report.ok()) << report.status();
  // The knobs made RocksDB busy, and kills did land inside its jobs (how
  // many depends on the host's timing).
  EXPECT_GT(report->flushes_started, report->kills);
  EXPECT_GT(report->kills_in_flush + report->kills_in_compaction, 0);
}

}  // namespace
}  // namespace topos::testing
