#include "server/exposure.h"

#include <arpa/inet.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace topos::server {
namespace {

absl::string_view Absl(std::string_view s) { return absl::string_view(s.data(), s.size()); }

// The host part of "host:port", "[v6]:port" or "ipv4:host:port".
std::string HostOf(std::string_view listen) {
  for (std::string_view scheme : {"ipv4:", "ipv6:", "dns:///", "dns:"}) {
    if (absl::StartsWith(Absl(listen), Absl(scheme))) listen.remove_prefix(scheme.size());
  }
  if (!listen.empty() && listen.front() == '[') {
    const size_t close = listen.find(']');
    return std::string(listen.substr(1, close == std::string_view::npos ? close : close - 1));
  }
  const size_t colon = listen.rfind(':');
  return std::string(listen.substr(0, colon));
}

}  // namespace

bool IsLoopbackAddress(std::string_view listen) {
  if (absl::StartsWith(Absl(listen), "unix:") || absl::StartsWith(Absl(listen), "unix-abstract:")) {
    return true;
  }
  const std::string host = HostOf(listen);
  if (host == "localhost") return true;
  in_addr v4{};
  if (inet_pton(AF_INET, host.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (inet_pton(AF_INET6, host.c_str(), &v6) == 1) {
    if (IN6_IS_ADDR_LOOPBACK(&v6)) return true;
    if (IN6_IS_ADDR_V4MAPPED(&v6)) return v6.s6_addr[12] == 127;
  }
  return false;
}

absl::StatusOr<std::vector<std::string>> CheckExposure(std::string_view listen,
                                                       const SecuritySettings& settings) {
  std::vector<std::string> notes;
  if (IsLoopbackAddress(listen)) {
    if (!settings.credentials_file) {
      notes.push_back(absl::StrCat("access is open (no --credentials-file): anyone on this host "
                                   "may read, stream into and delete every map via ",
                                   Absl(listen)));
    }
    return notes;
  }
  if (!settings.tls) {
    if (!settings.allow_insecure) {
      return absl::FailedPreconditionError(absl::StrCat(
          "refusing plaintext on the network address ", Absl(listen),
          ": give --tls-cert and --tls-key, listen on loopback, or pass --allow-insecure"));
    }
    notes.push_back(absl::StrCat("WARNING: plaintext on the network address ", Absl(listen),
                                 ", allowed by --allow-insecure: anyone on the path can read "
                                 "frames and tokens"));
  }
  if (!settings.credentials_file) {
    if (settings.mutual_tls) {
      notes.push_back("no --credentials-file: every client with a certificate from "
                      "--tls-client-ca has admin on every map");
    } else if (!settings.allow_insecure) {
      return absl::FailedPreconditionError(absl::StrCat(
          "refusing open access on the network address ", Absl(listen),
          ": give --credentials-file or --tls-client-ca, listen on loopback, or pass "
          "--allow-insecure"));
    } else {
      notes.push_back(absl::StrCat("WARNING: open access (no --credentials-file) on the network "
                                   "address ", Absl(listen), ", allowed by --allow-insecure"));
    }
  }
  return notes;
}

}  // namespace topos::server
