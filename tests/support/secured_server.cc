#include "tests/support/secured_server.h"

#include <fstream>
#include <utility>
#include <vector>

namespace topos::testing {

void SecuredServerTest::SetUp() {
  absl::StatusOr<TestPki> pki = TestPki::Create(scratch_.path());
  if (absl::IsFailedPrecondition(pki.status())) GTEST_SKIP() << pki.status();
  ASSERT_TRUE(pki.ok()) << pki.status();
  pki_ = std::make_unique<TestPki>(*std::move(pki));
  absl::StatusOr<IssuedCertificate> server_cert = pki_->Issue("server", LocalhostServer());
  ASSERT_TRUE(server_cert.ok()) << server_cert.status();
  server_cert_ = *server_cert;
  CertificateRequest robot_request;
  robot_request.subject = "/O=Fleet/CN=robot-7";
  absl::StatusOr<IssuedCertificate> robot_cert = pki_->Issue("robot", robot_request);
  ASSERT_TRUE(robot_cert.ok()) << robot_cert.status();
  robot_cert_ = *robot_cert;

  admin_ = *server::MakeToken("admin");
  reader_ = *server::MakeToken("reader");
  credentials_ = (scratch_.path() / "credentials.textproto").string();
  std::ofstream(credentials_)
      << PrincipalText("admin", admin_, R"(grant { maps: "*" role: ROLE_ADMIN })")
      << PrincipalText("reader", reader_, R"(grant { maps: "*" role: ROLE_READ })")
      << R"(principal { name: "robot-7" certificate_subject: "CN=robot-7,O=Fleet" )"
      << R"(grant { maps: "*" role: ROLE_NAVIGATE } })"
      << "\n";
  admin_file_ = WriteToken("admin.token", admin_.token);
  reader_file_ = WriteToken("reader.token", reader_.token);

  StartServer(/*mutual=*/false);
}

void SecuredServerTest::StartServer(bool mutual) {
  server_.reset();
  std::vector<std::string> flags = {"--worker-threads",   "2",
                                    "--tls-cert",         server_cert_.cert_file.string(),
                                    "--tls-key",          server_cert_.key_file.string(),
                                    "--credentials-file", credentials_};
  if (mutual) flags.insert(flags.end(), {"--tls-client-ca", pki_->ca().cert_file.string()});
  auto server = ServerProcess::Start(
      ServerBinaryPath(), (scratch_.path() / (mutual ? "db-mtls" : "db")).string(), flags);
  if (absl::IsNotFound(server.status())) GTEST_SKIP() << "topos-server is not built";
  ASSERT_TRUE(server.ok()) << server.status();
  server_ = std::move(*server);
}

std::string SecuredServerTest::WriteToken(const std::string& name, const std::string& token) const {
  const std::string path = (scratch_.path() / name).string();
  std::ofstream(path) << token << "\n";
  return path;
}

}  // namespace topos::testing
