// TestPki: a throw-away certificate authority and the certificates a TLS
// test needs, made with Debian's `openssl` command line in a scratch folder
// when the test runs. Nothing secret is committed; every key dies with the
// folder.
//
// Keys are P-256 (fast to make). Certificates are PEM files; the *_pem
// fields hold the same text for APIs that take strings.
//
// Not thread-safe: make and use one from a single test thread.
#ifndef TOPOS_TESTS_SUPPORT_TEST_PKI_H_
#define TOPOS_TESTS_SUPPORT_TEST_PKI_H_

#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/credentials.h"

namespace topos::testing {

// A key and its certificate, as files and as text.
struct IssuedCertificate {
  std::filesystem::path cert_file;
  std::filesystem::path key_file;
  std::string cert_pem;
  std::string key_pem;
};

struct CertificateRequest {
  // The subject, in openssl's "/CN=.../O=..." form.
  std::string subject = "/CN=localhost";
  // subjectAltName entries, e.g. "DNS:localhost", "IP:127.0.0.1"; empty for
  // none (client certificates).
  std::vector<std::string> alt_names;
  // Validity from now; a negative value makes a certificate whose notAfter is
  // already in the past (expired).
  int days = 2;
};

class TestPki {
 public:
  // A new CA (self-signed, "/CN=<ca_name>") with its files under `dir`, which
  // must exist. FAILED_PRECONDITION when openssl is missing or fails.
  static absl::StatusOr<TestPki> Create(const std::filesystem::path& dir,
                                        const std::string& ca_name = "Topos Test CA");

  // The CA's certificate (what a peer trusts).
  const IssuedCertificate& ca() const { return ca_; }

  // A certificate for `request`, signed by this CA. `name` names its files.
  absl::StatusOr<IssuedCertificate> Issue(const std::string& name,
                                          const CertificateRequest& request) const;

 private:
  TestPki(std::filesystem::path dir, IssuedCertificate ca) : dir_(std::move(dir)), ca_(ca) {}

  std::filesystem::path dir_;
  IssuedCertificate ca_;
};

// The server certificate most tests want: localhost and 127.0.0.1.
CertificateRequest LocalhostServer();

// A principal of a server credentials file (server/credentials.h) with
// `token`'s hash and `grants` (text format), one line.
std::string PrincipalText(const std::string& name, const server::NewToken& token,
                          const std::string& grants);

// The text of a file; empty when it cannot be read.
std::string ReadFileOrEmpty(const std::filesystem::path& path);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_TEST_PKI_H_
