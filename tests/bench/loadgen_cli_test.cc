// The topos-loadgen executable: CLI11 parsing (--help lists every flag, a
// bad value is exit code 2 with a message naming the flag) and a run against
// a topos-server with TLS and a credentials file, as a secured fleet server
// is (tests/support/secured_server.h makes the CA, certificates and server).
#include <unistd.h>

#include <memory>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/client/cli_runner.h"
#include "tests/support/secured_server.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

std::string LoadgenPath() { return std::string(TOPOS_BINARY_DIR) + "/bin/topos-loadgen"; }

CliResult RunLoadgen(std::vector<std::string> args) {
  args.insert(args.begin(), LoadgenPath());
  return RunProgram(args);
}

class LoadgenCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (::access(LoadgenPath().c_str(), X_OK) != 0) {
      GTEST_SKIP() << LoadgenPath() << " is not built; build the topos-loadgen target";
    }
  }
};

TEST_F(LoadgenCliTest, HelpListsEveryFlag) {
  CliResult help = RunLoadgen({"--help"});
  EXPECT_EQ(help.exit_code, 0) << help.err;
  for (const char* flag :
       {"--server",        "--server-pid",     "--spawn-server", "--data-dir",
        "--streams",       "--robots",         "--shared-map",   "--frames-per-stream",
        "--duration",      "--worker-threads", "--width",        "--height",
        "--fps",           "--gardens-point",  "--tls-ca",       "--tls-cert",
        "--tls-key",       "--token-file",     "--seconds",      "--json",
        "--find-capacity", "--max-robots",     "--max-p99-ms",   "--max-late-fraction",
        "--probe-attempts"}) {
    EXPECT_THAT(help.out, HasSubstr(flag));
  }
  EXPECT_THAT(help.out, HasSubstr("TOPOS_TLS_CA"));
}

TEST_F(LoadgenCliTest, BadValuesAreUsageErrorsNamingTheFlag) {
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"--server", "127.0.0.1:1", "--streams", "1,0"}, "--streams"},
      {{"--server", "127.0.0.1:1", "--fps", "fast"}, "--fps"},
      {{"--server", "127.0.0.1:1", "--frames-per-stream", "-3"}, "--frames-per-stream"},
      {{"--server", "127.0.0.1:1", "--width"}, "--width"},
      {{"--server", "127.0.0.1:1", "--tls-ca", "/nonexistent/ca.pem"}, "--tls-ca"},
      {{"--server", "127.0.0.1:1", "--colour", "red"}, "--colour"},
      {{"--server", "10.0.0.1:50051"}, "loopback only"},
      {{"--streams", "2"}, "exactly one of --server and --spawn-server"},
      {{"--spawn-server", "/bin/true"}, "--spawn-server needs --data-dir"},
      {{"--spawn-server", "/bin/true", "--data-dir", "/tmp/x", "--tls-ca", "/bin/true"},
       "--tls-ca"},
      // The channel's own check, made before any frame is rendered.
      {{"--server", "127.0.0.1:1", "--tls-ca", "/bin/true", "--tls-cert", "/bin/true"},
       "--tls-key"},
  };
  for (const Case& c : cases) {
    CliResult result = RunLoadgen(c.args);
    EXPECT_EQ(result.exit_code, 2) << c.message << "\n" << result.err;
    EXPECT_THAT(result.err, HasSubstr(c.message));
    EXPECT_THAT(result.err, HasSubstr("--help"));
    EXPECT_TRUE(result.out.empty()) << result.out;
  }
}

// TLS with the test CA and a credentials file with an admin (who may create
// the run's maps and navigate them) and a reader (who may not):
// tests/support/secured_server.h.
class LoadgenSecurityTest : public SecuredServerTest {
 protected:
  void SetUp() override {
    if (::access(LoadgenPath().c_str(), X_OK) != 0) {
      GTEST_SKIP() << LoadgenPath() << " is not built; build the topos-loadgen target";
    }
    SecuredServerTest::SetUp();
  }

  // A small bounded run over TLS to the server by the name its certificate
  // carries, then `extra`.
  std::vector<std::string> Run(std::vector<std::string> extra) const {
    std::vector<std::string> args = {LoadgenPath(),
                                     "--server",
                                     LocalhostTarget(),
                                     "--server-pid",
                                     std::to_string(server_->pid()),
                                     "--streams",
                                     "2",
                                     "--frames-per-stream",
                                     "6",
                                     "--width",
                                     "160",
                                     "--height",
                                     "120",
                                     "--worker-threads",
                                     "1",
                                     "--gardens-point",
                                     (scratch_.path() / "no-data").string()};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
};

TEST_F(LoadgenSecurityTest, TlsAndTokenFileRunEveryFrame) {
  CliResult run =
      RunProgram(Run({"--tls-ca", pki_->ca().cert_file.string(), "--token-file", admin_file_}));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  // The saturated table's row: 2 streams, 12 frames with a result each
  // (the run exits 1 when any frame is missing or refused).
  EXPECT_THAT(run.out, HasSubstr("| 2 | 12 |"));
}

TEST_F(LoadgenSecurityTest, TokenAndCaFromTheEnvironment) {
  std::vector<std::string> args = Run({});
  args.insert(args.begin(), {"/usr/bin/env", "TOPOS_TOKEN=" + admin_.token,
                             "TOPOS_TLS_CA=" + pki_->ca().cert_file.string()});
  CliResult run = RunProgram(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.out, HasSubstr("| 2 | 12 |"));
}

TEST_F(LoadgenSecurityTest, RefusedCredentialsFailTheRunWithoutQuotingTheToken) {
  // No token: the first CreateMap is refused.
  CliResult anonymous = RunProgram(Run({"--tls-ca", pki_->ca().cert_file.string()}));
  EXPECT_EQ(anonymous.exit_code, 1);
  EXPECT_THAT(anonymous.err, HasSubstr("CreateMap"));
  // A reader may not create the run's maps.
  CliResult reader =
      RunProgram(Run({"--tls-ca", pki_->ca().cert_file.string(), "--token-file", reader_file_}));
  EXPECT_EQ(reader.exit_code, 1);
  EXPECT_THAT(reader.err, HasSubstr("admin"));
  EXPECT_THAT(reader.err, Not(HasSubstr(reader_.token)));
  // Plaintext to a TLS server does not connect.
  CliResult plaintext = RunProgram(Run({"--token-file", admin_file_}));
  EXPECT_EQ(plaintext.exit_code, 1);
}

}  // namespace
}  // namespace topos::testing
