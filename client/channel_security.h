// ChannelSecurity: how a client reaches a secured topos-server — TLS with the
// CA that signed the server's certificate, optionally a client certificate
// (mutual TLS), optionally a bearer token — and the one function every
// client (topos-client, topos-loadgen, topos-eval --server, the library)
// makes its channel with.
//
// A token is sent as "authorization: Bearer <token>" on every call (a
// client interceptor), over TLS or, for a loopback server, plaintext. It is
// never logged. Prefer token_file or $TOPOS_TOKEN to a command-line token,
// which other users of the machine can see in ps.
//
// Plain value types and pure functions; thread-safe.
#ifndef TOPOS_CLIENT_CHANNEL_SECURITY_H_
#define TOPOS_CLIENT_CHANNEL_SECURITY_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "grpcpp/channel.h"
#include "grpcpp/security/credentials.h"
#include "grpcpp/support/channel_arguments.h"

namespace topos::client {

struct ChannelSecurity {
  // PEM file of the CA that signed the server's certificate; empty means
  // plaintext (loopback and tests).
  std::string tls_ca;
  // PEM client certificate and key, for servers started with
  // --tls-client-ca; both or neither.
  std::string tls_cert;
  std::string tls_key;
  // The bearer token, or a file holding it (first line); at most one.
  std::string token;
  std::string token_file;

  bool tls() const { return !tls_ca.empty(); }
};

// The channel credentials: TLS from the files, or insecure when tls_ca is
// empty. INVALID_ARGUMENT naming the option for half a client key pair or
// a client certificate without --tls-ca; NOT_FOUND for an unreadable file.
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> ChannelCredentialsFor(
    const ChannelSecurity& security);

// The token `security` carries (token, else token_file's first line, else
// $TOPOS_TOKEN), or empty for none.
absl::StatusOr<std::string> TokenFor(const ChannelSecurity& security);

// A channel to `target` with `security`'s credentials and token, and `args`.
absl::StatusOr<std::shared_ptr<grpc::Channel>> CreateSecureChannel(
    const std::string& target, const ChannelSecurity& security,
    const grpc::ChannelArguments& args = grpc::ChannelArguments());

}  // namespace topos::client

#endif  // TOPOS_CLIENT_CHANNEL_SECURITY_H_
