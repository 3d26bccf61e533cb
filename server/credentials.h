// Credentials: the parsed --credentials-file (proto/topos/v1/credentials.proto)
// — the principals, how each proves who it is (a bearer token or an mTLS
// certificate subject) and its role on each map pattern.
//
// Tokens have the form "<id>.<secret>". The id is public and picks the
// stored hash; the secret is checked as SHA-256(salt || secret) with a
// constant-time compare (OpenSSL's CRYPTO_memcmp). An unknown id costs the
// same hash and compare as a wrong secret. Nothing here logs a token.
//
// Immutable once made; thread-safe. Reloading makes a new Credentials.
#ifndef TOPOS_SERVER_CREDENTIALS_H_
#define TOPOS_SERVER_CREDENTIALS_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "topos/v1/credentials.pb.h"

namespace topos::server {

using topos::v1::Role;

// "read", "navigate", "admin".
std::string_view RoleName(Role role);

struct Grant {
  // A map id or an fnmatch glob over map ids.
  std::string maps;
  Role role = Role::ROLE_UNSPECIFIED;
};

struct Principal {
  std::string name;
  std::vector<Grant> grants;
};

// True when one of `principal`'s grants matches `map_id` with `role` or a
// role that includes it.
bool Allows(const Principal& principal, std::string_view map_id, Role role);

// True when `principal` may hold `role` on some map (a grant of that role or
// above exists): what ListMaps needs before it filters.
bool HoldsAnywhere(const Principal& principal, Role role);

class Credentials {
 public:
  // Parses a text-format topos.v1.Credentials and checks it: unique
  // principal names, token ids and certificate subjects; well-formed salts
  // and hashes; every grant with a pattern and a role. INVALID_ARGUMENT
  // naming the line or the principal and field.
  static absl::StatusOr<std::shared_ptr<const Credentials>> Parse(std::string_view text);

  // Reads and parses `path`. NOT_FOUND when it cannot be read.
  static absl::StatusOr<std::shared_ptr<const Credentials>> Load(const std::string& path);

  // The principal holding `token` ("<id>.<secret>"), or nullptr for a
  // malformed token, an unknown id or a wrong secret (indistinguishably).
  const Principal* FindByToken(std::string_view token) const;

  // The principal with this certificate subject, or nullptr.
  const Principal* FindByCertificateSubject(std::string_view subject) const;

  int principal_count() const { return static_cast<int>(principals_.size()); }

 private:
  struct StoredToken {
    std::string salt;    // bytes
    std::string digest;  // 32 bytes
    const Principal* principal = nullptr;
  };

  Credentials() = default;

  // Stable addresses: the maps below point into this.
  std::vector<std::unique_ptr<Principal>> principals_;
  absl::flat_hash_map<std::string, StoredToken> tokens_by_id_;
  absl::flat_hash_map<std::string, const Principal*> by_subject_;
};

// A new random token for `id` (32 random bytes from OpenSSL's RAND_bytes,
// base64url) and its TokenHash entry with a fresh 16-byte salt. The token is
// shown once to whoever makes it; only the hash goes in the file.
struct NewToken {
  std::string token;
  topos::v1::TokenHash hash;
};
absl::StatusOr<NewToken> MakeToken(std::string_view id);

// SHA-256(salt || secret) through OpenSSL's EVP interface.
std::string Sha256(std::string_view salt, std::string_view secret);

}  // namespace topos::server

#endif  // TOPOS_SERVER_CREDENTIALS_H_
