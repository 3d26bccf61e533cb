#include "server/credentials.h"

#include <fnmatch.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>

#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "google/protobuf/io/tokenizer.h"
#include "google/protobuf/text_format.h"

namespace topos::server {
namespace {

// Debian's absl has its own string_view, not an alias of std::string_view.
absl::string_view Absl(std::string_view s) { return absl::string_view(s.data(), s.size()); }

constexpr size_t kDigestBytes = 32;
constexpr size_t kMinSaltBytes = 8;
constexpr size_t kNewSaltBytes = 16;
constexpr size_t kNewSecretBytes = 32;

bool IsNameChar(char c, bool allow_dot) {
  return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' ||
         (allow_dot && c == '.');
}

bool IsName(std::string_view s, size_t max, bool allow_dot) {
  if (s.empty() || s.size() > max) return false;
  for (char c : s) {
    if (!IsNameChar(c, allow_dot)) return false;
  }
  return true;
}

// Hex text to bytes; false for odd length or a non-hex digit.
bool HexToBytes(std::string_view hex, std::string* bytes) {
  if (hex.size() % 2 != 0) return false;
  for (char c : hex) {
    if (!absl::ascii_isxdigit(static_cast<unsigned char>(c))) return false;
  }
  *bytes = absl::HexStringToBytes(Absl(hex));
  return true;
}

class CollectErrors : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int line, int column, const std::string& message) override {
    if (first_.empty()) first_ = absl::StrCat("line ", line + 1, ":", column + 1, ": ", message);
  }
  const std::string& first() const { return first_; }

 private:
  std::string first_;
};

absl::Status Invalid(int index, const std::string& name, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(
      "credentials: principal ", index + 1, name.empty() ? "" : absl::StrCat(" (", name, ")"),
      ": ", what));
}

}  // namespace

std::string_view RoleName(Role role) {
  switch (role) {
    case Role::ROLE_READ:
      return "read";
    case Role::ROLE_NAVIGATE:
      return "navigate";
    case Role::ROLE_ADMIN:
      return "admin";
    default:
      return "none";
  }
}

bool Allows(const Principal& principal, std::string_view map_id, Role role) {
  const std::string id(map_id);
  for (const Grant& grant : principal.grants) {
    if (grant.role < role) continue;
    // Map ids never contain '/', so FNM_PATHNAME would change nothing.
    if (fnmatch(grant.maps.c_str(), id.c_str(), 0) == 0) return true;
  }
  return false;
}

bool HoldsAnywhere(const Principal& principal, Role role) {
  for (const Grant& grant : principal.grants) {
    if (grant.role >= role) return true;
  }
  return false;
}

std::string Sha256(std::string_view salt, std::string_view secret) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  EVP_MD_CTX* context = EVP_MD_CTX_new();
  const bool ok = context != nullptr && EVP_DigestInit_ex(context, EVP_sha256(), nullptr) == 1 &&
                  EVP_DigestUpdate(context, salt.data(), salt.size()) == 1 &&
                  EVP_DigestUpdate(context, secret.data(), secret.size()) == 1 &&
                  EVP_DigestFinal_ex(context, digest, &length) == 1;
  EVP_MD_CTX_free(context);
  // EVP_sha256 fails only when OpenSSL cannot allocate; an empty digest
  // then matches nothing.
  if (!ok) return std::string();
  return std::string(reinterpret_cast<const char*>(digest), length);
}

absl::StatusOr<std::shared_ptr<const Credentials>> Credentials::Parse(std::string_view text) {
  topos::v1::Credentials file;
  google::protobuf::TextFormat::Parser parser;
  CollectErrors errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(std::string(text), &file)) {
    return absl::InvalidArgumentError(absl::StrCat("credentials: ", errors.first()));
  }
  std::shared_ptr<Credentials> credentials(new Credentials());
  absl::flat_hash_map<std::string, int> names;
  for (int i = 0; i < file.principal_size(); ++i) {
    const topos::v1::Principal& in = file.principal(i);
    if (!IsName(in.name(), 128, /*allow_dot=*/true)) {
      return Invalid(i, "", "name must be 1-128 of [A-Za-z0-9._-]");
    }
    if (!names.emplace(in.name(), i).second) return Invalid(i, in.name(), "name is used twice");
    if (in.token_size() == 0 && in.certificate_subject_size() == 0) {
      return Invalid(i, in.name(), "needs a token or a certificate_subject");
    }
    auto principal = std::make_unique<Principal>();
    principal->name = in.name();
    for (int g = 0; g < in.grant_size(); ++g) {
      const topos::v1::Grant& grant = in.grant(g);
      if (grant.maps().empty()) {
        return Invalid(i, in.name(), absl::StrCat("grant ", g + 1, ": maps is empty"));
      }
      if (grant.role() == Role::ROLE_UNSPECIFIED) {
        return Invalid(i, in.name(), absl::StrCat("grant ", g + 1, ": role is unspecified"));
      }
      principal->grants.push_back(Grant{grant.maps(), grant.role()});
    }
    for (int t = 0; t < in.token_size(); ++t) {
      const topos::v1::TokenHash& token = in.token(t);
      const std::string where = absl::StrCat("token ", t + 1, ": ");
      if (!IsName(token.id(), 64, /*allow_dot=*/false)) {
        return Invalid(i, in.name(), where + "id must be 1-64 of [A-Za-z0-9_-]");
      }
      StoredToken stored;
      stored.principal = principal.get();
      if (!HexToBytes(token.salt(), &stored.salt) || stored.salt.size() < kMinSaltBytes) {
        return Invalid(i, in.name(), where + "salt must be at least 16 hex digits");
      }
      if (!HexToBytes(token.sha256(), &stored.digest) || stored.digest.size() != kDigestBytes) {
        return Invalid(i, in.name(), where + "sha256 must be 64 hex digits");
      }
      if (!credentials->tokens_by_id_.emplace(token.id(), std::move(stored)).second) {
        return Invalid(i, in.name(), where + "id '" + token.id() + "' is used twice");
      }
    }
    for (const std::string& subject : in.certificate_subject()) {
      if (subject.empty()) return Invalid(i, in.name(), "certificate_subject is empty");
      if (!credentials->by_subject_.emplace(subject, principal.get()).second) {
        return Invalid(i, in.name(), "certificate_subject '" + subject + "' is used twice");
      }
    }
    credentials->principals_.push_back(std::move(principal));
  }
  return std::shared_ptr<const Credentials>(std::move(credentials));
}

absl::StatusOr<std::shared_ptr<const Credentials>> Credentials::Load(const std::string& path) {
  std::ifstream file(path);
  if (!file) return absl::NotFoundError(absl::StrCat("cannot read credentials file ", path));
  std::stringstream contents;
  contents << file.rdbuf();
  absl::StatusOr<std::shared_ptr<const Credentials>> parsed = Parse(contents.str());
  if (!parsed.ok()) {
    return absl::Status(parsed.status().code(),
                        absl::StrCat(path, ": ", parsed.status().message()));
  }
  return parsed;
}

const Principal* Credentials::FindByToken(std::string_view token) const {
  // Every path below computes one hash and one compare, so the time taken
  // does not tell a wrong secret from an unknown id or a malformed token.
  static const StoredToken* const kDecoy = new StoredToken{
      std::string(kNewSaltBytes, '\0'), std::string(kDigestBytes, '\0'), nullptr};
  const size_t dot = token.find('.');
  const StoredToken* stored = kDecoy;
  std::string_view secret = token;
  if (dot != std::string_view::npos) {
    auto it = tokens_by_id_.find(Absl(token.substr(0, dot)));
    if (it != tokens_by_id_.end()) stored = &it->second;
    secret = token.substr(dot + 1);
  }
  const std::string digest = Sha256(stored->salt, secret);
  const bool match = digest.size() == kDigestBytes &&
                     CRYPTO_memcmp(digest.data(), stored->digest.data(), kDigestBytes) == 0;
  return match && !secret.empty() ? stored->principal : nullptr;
}

const Principal* Credentials::FindByCertificateSubject(std::string_view subject) const {
  auto it = by_subject_.find(Absl(subject));
  return it == by_subject_.end() ? nullptr : it->second;
}

absl::StatusOr<NewToken> MakeToken(std::string_view id) {
  if (!IsName(id, 64, /*allow_dot=*/false)) {
    return absl::InvalidArgumentError("token id must be 1-64 of [A-Za-z0-9_-]");
  }
  unsigned char secret_bytes[kNewSecretBytes];
  unsigned char salt[kNewSaltBytes];
  if (RAND_bytes(secret_bytes, sizeof(secret_bytes)) != 1 || RAND_bytes(salt, sizeof(salt)) != 1) {
    return absl::InternalError("OpenSSL's RAND_bytes failed");
  }
  const std::string secret = absl::WebSafeBase64Escape(
      absl::string_view(reinterpret_cast<const char*>(secret_bytes), sizeof(secret_bytes)));
  const std::string salt_bytes(reinterpret_cast<const char*>(salt), sizeof(salt));
  NewToken made;
  made.token = absl::StrCat(Absl(id), ".", secret);
  made.hash.set_id(std::string(id));
  made.hash.set_salt(absl::BytesToHexString(salt_bytes));
  made.hash.set_sha256(absl::BytesToHexString(Sha256(salt_bytes, secret)));
  OPENSSL_cleanse(secret_bytes, sizeof(secret_bytes));
  return made;
}

}  // namespace topos::server
