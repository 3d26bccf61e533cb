// SecuredServerTest: the set-up every test of an executable against a
// secured topos-server repeats — a throw-away CA (test_pki.h), a server
// certificate for localhost, a robot's client certificate, a credentials
// file with an admin, a reader and the robot (by its certificate subject),
// the two tokens in files, and a `topos-server` process with TLS and those
// credentials (tests/scripting/server_process.h).
//
// SetUp() skips the test visibly when openssl or topos-server is missing.
// Derived fixtures that override SetUp() call SecuredServerTest::SetUp()
// first and return when IsSkipped().
//
// Not thread-safe; one test thread owns it.
#ifndef TOPOS_TESTS_SUPPORT_SECURED_SERVER_H_
#define TOPOS_TESTS_SUPPORT_SECURED_SERVER_H_

#include <memory>
#include <string>

#include "gtest/gtest.h"
#include "server/credentials.h"
#include "tests/scripting/server_process.h"
#include "tests/support/test_data.h"
#include "tests/support/test_pki.h"

namespace topos::testing {

class SecuredServerTest : public ::testing::Test {
 protected:
  void SetUp() override;

  // (Re)starts the server: TLS with the CA's localhost certificate and the
  // credentials file; `mutual`: every client must present a certificate
  // the CA signed (--tls-client-ca).
  void StartServer(bool mutual);

  // A file under the scratch folder holding `token` (one line).
  std::string WriteToken(const std::string& name, const std::string& token) const;

  // "localhost:PORT": the name the server's certificate carries.
  std::string LocalhostTarget() const { return "localhost:" + std::to_string(server_->port()); }

  ScratchDir scratch_;
  std::unique_ptr<TestPki> pki_;
  IssuedCertificate server_cert_;
  // Subject "/O=Fleet/CN=robot-7": the credentials file's principal robot-7
  // (ROLE_NAVIGATE on every map) when the server is mutual.
  IssuedCertificate robot_cert_;
  std::string credentials_;
  server::NewToken admin_;   // ROLE_ADMIN on every map
  server::NewToken reader_;  // ROLE_READ on every map
  std::string admin_file_;
  std::string reader_file_;
  std::unique_ptr<ServerProcess> server_;
};

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_SECURED_SERVER_H_
