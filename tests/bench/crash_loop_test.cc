// The seeded crash loop (bench/lib/crash_loop.h), bounded for `make test`:
// 20 SIGKILLs of the real topos-server under five robots on three maps and
// an admin client exporting, importing and deleting maps. `make stress`
// runs the same loop with many more kills (topos-crashloop).
#include <unistd.h>

#include "bench/lib/crash_loop.h"
#include "gtest/gtest.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

std::string ServerBinary() { return std::string(TOPOS_BINARY_DIR) + "/bin/topos-server"; }

TEST(CrashLoopTest, TwentySeededKillsLoseNothingAcknowledgedOrAnnounced) {
  if (access(ServerBinary().c_str(), X_OK) != 0) GTEST_SKIP() << "topos-server not built";
  ScratchDir dir;
  bench::CrashLoopOptions options;
  options.server_binary = ServerBinary();
  options.data_dir = (dir.path() / "db").string();
  options.seed = 12;
  options.kills = 20;
  options.log = [](const std::string& line) { std::printf("%s\n", line.c_str()); };
  absl::StatusOr<bench::CrashLoopReport> report = bench::RunCrashLoop(options);
  ASSERT_TRUE(report.ok()) << report.status();
  std::printf("%s\n", bench::CrashLoopReportJson(*report).c_str());
  for (const std::string& violation : report->violations) ADD_FAILURE() << violation;
  EXPECT_EQ(report->kills, 20);
  EXPECT_EQ(report->restarts, 20);
  EXPECT_EQ(report->data_dir_checks, 21);
  // The loop did real work between the kills, or it proves nothing.
  EXPECT_GT(report->sessions_resumed, 0);
  EXPECT_GT(report->resent_frames_checked, 0);
  EXPECT_GT(report->places_announced, 0);
  EXPECT_GT(report->place_checks, report->places_announced);
  EXPECT_GT(report->frames_acknowledged, 0);
  EXPECT_GT(report->imports_acknowledged, 0);
}

}  // namespace
}  // namespace topos::testing
