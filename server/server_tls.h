// ServerTls: the server's TLS (and mutual TLS) credentials, reloadable.
//
// The certificate chain, its key and the client CA come from files. Reload()
// (SIGHUP) reads and checks them again (the key must match the certificate,
// every PEM must parse); a good set replaces the old one for new
// connections, a bad set is refused and the old one stays. Open connections
// and their streams are never touched: gRPC's SSL server credentials ask
// the config fetcher below at each new handshake whether a newer set exists
// (grpc_ssl_server_credentials_create_options_using_config_fetcher).
//
// With a client CA, every client must present a certificate signed by it
// (GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY); its subject
// is the caller's identity for --credentials-file (server/access_control.h).
//
// Ownership: credentials() borrows this object; it must outlive the
// grpc::Server built with them. Thread-safe.
#ifndef TOPOS_SERVER_SERVER_TLS_H_
#define TOPOS_SERVER_SERVER_TLS_H_

#include <memory>
#include <optional>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "grpc/grpc_security.h"
#include "grpcpp/security/server_credentials.h"

namespace topos::server {

struct TlsFiles {
  std::string cert_file;       // PEM certificate chain, leaf first
  std::string key_file;        // PEM private key of the leaf
  std::string client_ca_file;  // PEM CA bundle; empty = no client certificates
};

// The contents of a TlsFiles, checked.
struct TlsPem {
  std::string cert_chain;
  std::string private_key;
  std::string client_ca;
};

// Reads `files` and checks them with OpenSSL: INVALID_ARGUMENT naming the
// file when a PEM does not parse or the key is not the certificate's,
// NOT_FOUND when a file cannot be read. Never puts key material in a message.
absl::StatusOr<TlsPem> ReadTlsFiles(const TlsFiles& files);

class ServerTls {
 public:
  // Reads and checks `files` (see ReadTlsFiles).
  static absl::StatusOr<std::unique_ptr<ServerTls>> Create(const TlsFiles& files);

  ServerTls(const ServerTls&) = delete;
  ServerTls& operator=(const ServerTls&) = delete;

  // Credentials for grpc::ServerBuilder::AddListeningPort.
  std::shared_ptr<grpc::ServerCredentials> credentials();

  // Re-reads the files; OK when the new set will serve the next handshakes,
  // else the error and the old set stays.
  absl::Status Reload();

  bool mutual() const { return !files_.client_ca_file.empty(); }

  // How many sets gRPC has taken (1 after start; +1 per good Reload once a
  // handshake has happened). For tests and logs.
  int generations_served() const;

 private:
  explicit ServerTls(TlsFiles files, TlsPem pem);

  static grpc_ssl_certificate_config_reload_status Fetch(
      void* self, grpc_ssl_server_certificate_config** config);

  const TlsFiles files_;
  mutable absl::Mutex mutex_;
  // The newest checked set not yet handed to gRPC.
  std::optional<TlsPem> pending_ ABSL_GUARDED_BY(mutex_);
  int generations_served_ ABSL_GUARDED_BY(mutex_) = 0;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_SERVER_TLS_H_
