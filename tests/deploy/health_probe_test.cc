// topos-health-probe, the container image's HEALTHCHECK, against a real
// topos-server: SERVING is exit 0, an unknown service 1, usage errors 2
// (CLI11: --help lists the flags), no answer 3.
#include <unistd.h>

#include <memory>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/client/cli_runner.h"
#include "tests/scripting/server_process.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;

std::string ProbePath() { return std::string(TOPOS_BINARY_DIR) + "/bin/topos-health-probe"; }

CliResult Probe(std::vector<std::string> args) {
  args.insert(args.begin(), ProbePath());
  return RunProgram(args);
}

class HealthProbeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (::access(ProbePath().c_str(), X_OK) != 0) GTEST_SKIP() << ProbePath() << " is not built";
  }
};

TEST_F(HealthProbeTest, ExitCodesSayWhatTheServerAnswered) {
  ScratchDir dir;
  auto server = ServerProcess::Start(ServerBinaryPath(), (dir.path() / "db").string(), {});
  if (absl::IsNotFound(server.status())) GTEST_SKIP() << "topos-server is not built";
  ASSERT_TRUE(server.ok()) << server.status();
  CliResult serving = Probe({(*server)->target()});
  EXPECT_EQ(serving.exit_code, 0) << serving.out << serving.err;
  EXPECT_THAT(serving.out, HasSubstr("SERVING"));
  CliResult unknown = Probe({"--service", "no.such.Service", (*server)->target()});
  EXPECT_EQ(unknown.exit_code, 1) << unknown.out;
  const std::string gone = (*server)->target();
  server->reset();  // stopped: nothing answers on its port
  CliResult down = Probe({"--timeout-ms", "500", gone});
  EXPECT_EQ(down.exit_code, 3) << down.out;
}

TEST_F(HealthProbeTest, UsageErrorsAreExitTwoAndHelpListsTheFlags) {
  CliResult help = Probe({"--help"});
  EXPECT_EQ(help.exit_code, 0);
  for (const char* flag : {"--timeout-ms", "--service", "target"}) {
    EXPECT_THAT(help.out, HasSubstr(flag));
  }
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{},
                                             {"--timeout-ms", "0", "127.0.0.1:1"},
                                             {"--timeout-ms", "soon", "127.0.0.1:1"},
                                             {"--colour", "red", "127.0.0.1:1"},
                                             {"127.0.0.1:1", "127.0.0.1:2"}}) {
    CliResult usage = Probe(args);
    EXPECT_EQ(usage.exit_code, 2) << usage.err;
    EXPECT_THAT(usage.err, HasSubstr("--help"));
  }
}

}  // namespace
}  // namespace topos::testing
