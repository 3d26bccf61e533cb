// topos-health-probe, the container image's HEALTHCHECK, against a real
// topos-server: SERVING is exit 0, an unknown service 1, usage errors 2
// (CLI11: --help lists the flags), no answer 3; and the same over TLS and
// mutual TLS as topos-client reaches a secured server
// (tests/support/secured_server.h).
#include <unistd.h>

#include <memory>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/client/cli_runner.h"
#include "tests/scripting/server_process.h"
#include "tests/support/secured_server.h"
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
  for (const char* flag : {"--timeout-ms", "--service", "--tls-ca", "--tls-cert", "--tls-key",
                           "--token-file", "target"}) {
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

// A secured server: TLS with the test CA, a credentials file.
class HealthProbeTlsTest : public SecuredServerTest {
 protected:
  void SetUp() override {
    if (::access(ProbePath().c_str(), X_OK) != 0) GTEST_SKIP() << ProbePath() << " is not built";
    SecuredServerTest::SetUp();
  }

  // --tls-ca with the test CA, then `args`, then the server by its name.
  std::vector<std::string> Tls(std::vector<std::string> args) const {
    args.insert(args.begin(), {"--timeout-ms", "3000", "--tls-ca", pki_->ca().cert_file.string()});
    args.push_back(LocalhostTarget());
    return args;
  }
};

TEST_F(HealthProbeTlsTest, TlsWithTheServersCaIsServingWithOrWithoutAToken) {
  CliResult serving = Probe(Tls({}));
  EXPECT_EQ(serving.exit_code, 0) << serving.out << serving.err;
  EXPECT_THAT(serving.out, HasSubstr("SERVING"));
  CliResult with_token = Probe(Tls({"--token-file", reader_file_}));
  EXPECT_EQ(with_token.exit_code, 0) << with_token.out << with_token.err;
  CliResult unknown = Probe(Tls({"--service", "no.such.Service"}));
  EXPECT_EQ(unknown.exit_code, 1) << unknown.out << unknown.err;
}

TEST_F(HealthProbeTlsTest, PlaintextOrAnUntrustedCaGetsNoAnswer) {
  CliResult plaintext = Probe({"--timeout-ms", "1000", LocalhostTarget()});
  EXPECT_EQ(plaintext.exit_code, 3) << plaintext.out;
  absl::StatusOr<TestPki> other = TestPki::Create(scratch_.path(), "Other CA");
  ASSERT_TRUE(other.ok()) << other.status();
  CliResult untrusted = Probe(
      {"--timeout-ms", "1000", "--tls-ca", other->ca().cert_file.string(), LocalhostTarget()});
  EXPECT_EQ(untrusted.exit_code, 3) << untrusted.out;
}

TEST_F(HealthProbeTlsTest, MutualTlsNeedsTheClientCertificate) {
  ASSERT_NO_FATAL_FAILURE(StartServer(/*mutual=*/true));
  CliResult without = Probe(Tls({}));
  EXPECT_EQ(without.exit_code, 3) << without.out;
  CliResult with = Probe(Tls(
      {"--tls-cert", robot_cert_.cert_file.string(), "--tls-key", robot_cert_.key_file.string()}));
  EXPECT_EQ(with.exit_code, 0) << with.out << with.err;
  EXPECT_THAT(with.out, HasSubstr("SERVING"));
}

TEST_F(HealthProbeTlsTest, HalfAKeyPairIsAUsageError) {
  CliResult half = Probe(Tls({"--tls-cert", robot_cert_.cert_file.string()}));
  EXPECT_EQ(half.exit_code, 2) << half.out;
  EXPECT_THAT(half.err, HasSubstr("--tls-key"));
  CliResult missing = Probe(Tls({"--tls-cert", "/nonexistent/cert.pem"}));
  EXPECT_EQ(missing.exit_code, 2) << missing.out;
  EXPECT_THAT(missing.err, HasSubstr("--tls-cert"));
}

}  // namespace
}  // namespace topos::testing
