// Exposure: whether a listen address and the security settings belong
// together — the server's refusal to be open on a network by accident.
//
//  * Plaintext is refused on any non-loopback address unless
//    allow_insecure (robots' Wi-Fi is not a private wire).
//  * Open access (no credentials file) is refused on any non-loopback
//    address unless mutual TLS is on (then holding a certificate from the
//    client CA is the permission) or allow_insecure.
//
// Loopback: 127.0.0.0/8, ::1, "localhost" and unix sockets. Anything else,
// including 0.0.0.0, [::] and other host names, is a network address.
//
// Pure functions; thread-safe.
#ifndef TOPOS_SERVER_EXPOSURE_H_
#define TOPOS_SERVER_EXPOSURE_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace topos::server {

bool IsLoopbackAddress(std::string_view listen);

struct SecuritySettings {
  bool tls = false;
  bool mutual_tls = false;
  bool credentials_file = false;
  bool allow_insecure = false;
};

// The lines to log about what is allowed only because of allow_insecure (or
// open by design), or FAILED_PRECONDITION saying which flag is missing.
absl::StatusOr<std::vector<std::string>> CheckExposure(std::string_view listen,
                                                       const SecuritySettings& settings);

}  // namespace topos::server

#endif  // TOPOS_SERVER_EXPOSURE_H_
