// topos-client against a secured topos-server process: TLS with a throw-away
// CA and a credentials file with three principals (tests/support/
// secured_server.h). Checks that --tls-ca, --token-file, $TOPOS_TOKEN and
// --tls-cert/--tls-key reach every kind of call (unary, Navigate, WatchMap,
// ExportMap), and that each refusal is the exit code and message a script
// can act on.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/client/cli_fixture.h"
#include "tests/client/cli_runner.h"
#include "tests/support/secured_server.h"
#include "tests/support/test_data.h"
#include "tests/support/test_pki.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

class CliSecurityTest : public SecuredServerTest {
 protected:
  // The server's address by name (its certificate names localhost), over
  // TLS trusting the test CA, then `args`.
  std::vector<std::string> Tls(std::vector<std::string> args) const {
    args.insert(args.begin(),
                {"--server", LocalhostTarget(), "--tls-ca", pki_->ca().cert_file.string()});
    return args;
  }
};

TEST_F(CliSecurityTest, TokenFileOverTlsCreatesListsAndExports) {
  CliResult created = RunCli(Tls({"--token-file", admin_file_, "maps", "create", "lab"}));
  ASSERT_EQ(created.exit_code, 0) << created.err;
  CliResult list = RunCli(Tls({"--token-file", reader_file_, "maps", "list"}));
  ASSERT_EQ(list.exit_code, 0) << list.err;
  EXPECT_THAT(list.out, HasSubstr("maps/lab"));
  const std::string archive = (scratch_.path() / "lab.topos").string();
  CliResult exported = RunCli(Tls({"--token-file", reader_file_, "export", "lab", archive}));
  EXPECT_EQ(exported.exit_code, 0) << exported.err;
  EXPECT_TRUE(std::filesystem::exists(archive));
}

TEST_F(CliSecurityTest, TokenFromTheEnvironment) {
  CliResult list =
      RunProgram({"/usr/bin/env", "TOPOS_TOKEN=" + reader_.token, ClientBinaryPath(), "--server",
                  LocalhostTarget(), "--tls-ca", pki_->ca().cert_file.string(), "maps", "list"});
  EXPECT_EQ(list.exit_code, 0) << list.err;
}

TEST_F(CliSecurityTest, RefusalsAreCredentialExitCodesAndNeverQuoteTheToken) {
  CliResult anonymous = RunCli(Tls({"maps", "list"}));
  EXPECT_EQ(anonymous.exit_code, 7) << anonymous.err;
  const std::string wrong = WriteToken("wrong.token", admin_.token + "x");
  CliResult wrong_token = RunCli(Tls({"--token-file", wrong, "maps", "list"}));
  EXPECT_EQ(wrong_token.exit_code, 7) << wrong_token.err;
  EXPECT_THAT(wrong_token.err, Not(HasSubstr(admin_.token)));
  // A reader may not create.
  CliResult create = RunCli(Tls({"--token-file", reader_file_, "maps", "create", "lab"}));
  EXPECT_EQ(create.exit_code, 7) << create.err;
  EXPECT_THAT(create.err, HasSubstr("lab")) << create.err;
}

TEST_F(CliSecurityTest, PlaintextOrAnUntrustedCaDoesNotConnect) {
  const std::string target = LocalhostTarget();
  CliResult plaintext = RunCli(
      {"--server", target, "--connect-timeout", "1", "--token-file", admin_file_, "maps", "list"});
  EXPECT_EQ(plaintext.exit_code, 3) << plaintext.err;
  absl::StatusOr<TestPki> other = TestPki::Create(scratch_.path(), "Other CA");
  ASSERT_TRUE(other.ok()) << other.status();
  CliResult untrusted =
      RunCli({"--server", target, "--connect-timeout", "1", "--tls-ca",
              other->ca().cert_file.string(), "--token-file", admin_file_, "maps", "list"});
  EXPECT_EQ(untrusted.exit_code, 3) << untrusted.err;
}

TEST_F(CliSecurityTest, MutualTlsRobotStreamsByItsCertificateAlone) {
  ASSERT_NO_FATAL_FAILURE(StartServer(/*mutual=*/true));
  const std::vector<std::string> robot = {"--tls-cert", robot_cert_.cert_file.string(), "--tls-key",
                                          robot_cert_.key_file.string()};
  // Without a client certificate the handshake fails.
  EXPECT_EQ(RunCli(Tls({"--connect-timeout", "1", "--token-file", admin_file_, "maps", "list"}))
                .exit_code,
            3);
  // A token wins over the certificate's subject: the admin creates.
  std::vector<std::string> create = robot;
  create.insert(create.end(), {"--token-file", admin_file_, "maps", "create", "walk"});
  CliResult created = RunCli(Tls(create));
  ASSERT_EQ(created.exit_code, 0) << created.err;
  const auto folder = SyntheticFolder("cloudy", 48);
  // The robot is a principal by its certificate alone.
  std::vector<std::string> stream_args = robot;
  stream_args.insert(stream_args.end(),
                     {"stream", "--map", "walk", "--robot", "r7", "--images", folder});
  CliResult stream = RunCli(Tls(stream_args));
  ASSERT_EQ(stream.exit_code, 0) << stream.out << stream.err;
  EXPECT_THAT(stream.out, HasSubstr("learned as place"));
  // The reader (certificate plus token) sees the places; it may not stream.
  std::vector<std::string> places_args = robot;
  places_args.insert(places_args.end(), {"--token-file", reader_file_, "places", "list", "walk"});
  CliResult places = RunCli(Tls(places_args));
  EXPECT_EQ(places.exit_code, 0) << places.err;
  EXPECT_THAT(places.out, HasSubstr("place 1"));
  std::vector<std::string> refused_args = robot;
  refused_args.insert(refused_args.end(), {"--token-file", reader_file_, "stream", "--map", "walk",
                                           "--robot", "r8", "--images", folder});
  CliResult refused = RunCli(Tls(refused_args));
  EXPECT_EQ(refused.exit_code, 7) << refused.out << refused.err;
}

TEST_F(CliSecurityTest, HalfAKeyPairIsAUsageError) {
  CliResult half = RunCli(Tls({"--tls-cert", robot_cert_.cert_file.string(), "maps", "list"}));
  EXPECT_NE(half.exit_code, 0);
  EXPECT_THAT(half.err, HasSubstr("--tls-key"));
}

}  // namespace
}  // namespace topos::testing
