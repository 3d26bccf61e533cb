#include "server/server_tls.h"

#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <fstream>
#include <sstream>
#include <utility>

#include "absl/strings/str_cat.h"
#include "grpc/grpc.h"

namespace topos::server {
namespace {

// grpc::ServerCredentials around C-core SSL credentials made with a config
// fetcher, which grpc++ has no factory for. AddPortToServer is what
// grpc::Server calls to bind a port with these credentials.
class FetcherServerCredentials final : public grpc::ServerCredentials {
 public:
  explicit FetcherServerCredentials(grpc_server_credentials* c_credentials)
      : c_credentials_(c_credentials) {}
  ~FetcherServerCredentials() override { grpc_server_credentials_release(c_credentials_); }

  // Unused: callers are authenticated in server/access_control.h, which
  // also serves plaintext loopback listeners.
  void SetAuthMetadataProcessor(const std::shared_ptr<grpc::AuthMetadataProcessor>&) override {}

 private:
  int AddPortToServer(const std::string& addr, grpc_server* server) override {
    return grpc_server_add_http2_port(server, addr.c_str(), c_credentials_);
  }

  grpc_server_credentials* const c_credentials_;
};

absl::StatusOr<std::string> ReadFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", what, " ", path));
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

struct BioDeleter {
  void operator()(BIO* bio) const { BIO_free(bio); }
};
struct X509Deleter {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyDeleter {
  void operator()(EVP_PKEY* key) const { EVP_PKEY_free(key); }
};
using Bio = std::unique_ptr<BIO, BioDeleter>;
using Certificate = std::unique_ptr<X509, X509Deleter>;

Bio MemoryBio(const std::string& pem) {
  return Bio(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())));
}

// Every certificate of a PEM bundle; empty when none parses.
std::vector<Certificate> ParseCertificates(const std::string& pem) {
  std::vector<Certificate> certificates;
  Bio bio = MemoryBio(pem);
  while (bio != nullptr) {
    X509* certificate = PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr);
    if (certificate == nullptr) break;
    certificates.emplace_back(certificate);
  }
  ERR_clear_error();  // the end of the bundle reads as an error
  return certificates;
}

absl::Status Invalid(const std::string& path, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(path, ": ", what));
}

}  // namespace

absl::StatusOr<TlsPem> ReadTlsFiles(const TlsFiles& files) {
  TlsPem pem;
  absl::StatusOr<std::string> cert = ReadFile(files.cert_file, "TLS certificate");
  if (!cert.ok()) return cert.status();
  absl::StatusOr<std::string> key = ReadFile(files.key_file, "TLS key");
  if (!key.ok()) return key.status();
  pem.cert_chain = *std::move(cert);
  pem.private_key = *std::move(key);

  std::vector<Certificate> chain = ParseCertificates(pem.cert_chain);
  if (chain.empty()) return Invalid(files.cert_file, "no PEM certificate");
  Bio key_bio = MemoryBio(pem.private_key);
  std::unique_ptr<EVP_PKEY, KeyDeleter> private_key(
      key_bio ? PEM_read_bio_PrivateKey(key_bio.get(), nullptr, nullptr, nullptr) : nullptr);
  ERR_clear_error();
  if (private_key == nullptr) {
    return Invalid(files.key_file, "no PEM private key (or it is encrypted)");
  }
  if (X509_check_private_key(chain.front().get(), private_key.get()) != 1) {
    ERR_clear_error();
    return Invalid(files.key_file, absl::StrCat("is not the key of ", files.cert_file));
  }
  if (X509_cmp_current_time(X509_get0_notAfter(chain.front().get())) < 0) {
    return Invalid(files.cert_file, "the certificate has expired");
  }
  if (!files.client_ca_file.empty()) {
    absl::StatusOr<std::string> ca = ReadFile(files.client_ca_file, "TLS client CA");
    if (!ca.ok()) return ca.status();
    pem.client_ca = *std::move(ca);
    if (ParseCertificates(pem.client_ca).empty()) {
      return Invalid(files.client_ca_file, "no PEM certificate");
    }
  }
  return pem;
}

ServerTls::ServerTls(TlsFiles files, TlsPem pem) : files_(std::move(files)) {
  pending_ = std::move(pem);
}

absl::StatusOr<std::unique_ptr<ServerTls>> ServerTls::Create(const TlsFiles& files) {
  absl::StatusOr<TlsPem> pem = ReadTlsFiles(files);
  if (!pem.ok()) return pem.status();
  return std::unique_ptr<ServerTls>(new ServerTls(files, *std::move(pem)));
}

std::shared_ptr<grpc::ServerCredentials> ServerTls::credentials() {
  grpc_ssl_server_credentials_options* options =
      grpc_ssl_server_credentials_create_options_using_config_fetcher(
          mutual() ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                   : GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE,
          &ServerTls::Fetch, this);
  // Takes ownership of `options`.
  grpc_server_credentials* c_credentials =
      grpc_ssl_server_credentials_create_with_options(options);
  return std::make_shared<FetcherServerCredentials>(c_credentials);
}

absl::Status ServerTls::Reload() {
  absl::StatusOr<TlsPem> pem = ReadTlsFiles(files_);
  if (!pem.ok()) return pem.status();
  absl::MutexLock lock(&mutex_);
  pending_ = *std::move(pem);
  return absl::OkStatus();
}

int ServerTls::generations_served() const {
  absl::MutexLock lock(&mutex_);
  return generations_served_;
}

grpc_ssl_certificate_config_reload_status ServerTls::Fetch(
    void* self, grpc_ssl_server_certificate_config** config) {
  auto* tls = static_cast<ServerTls*>(self);
  absl::MutexLock lock(&tls->mutex_);
  if (!tls->pending_.has_value()) return GRPC_SSL_CERTIFICATE_CONFIG_RELOAD_UNCHANGED;
  const TlsPem& pem = *tls->pending_;
  const grpc_ssl_pem_key_cert_pair pair = {pem.private_key.c_str(), pem.cert_chain.c_str()};
  // Copies every string. gRPC asserts that a fetched config has client
  // roots even when it asks for no client certificate; without mTLS the
  // server's own chain stands in, and is never used.
  *config = grpc_ssl_server_certificate_config_create(
      pem.client_ca.empty() ? pem.cert_chain.c_str() : pem.client_ca.c_str(), &pair, 1);
  tls->pending_.reset();
  ++tls->generations_served_;
  return GRPC_SSL_CERTIFICATE_CONFIG_RELOAD_NEW;
}

}  // namespace topos::server
