// A --credentials-file's contents: server/credentials.h's Credentials::Parse,
// then token and certificate lookups and grant checks on what parsed.
//
// Invariant: a file that parses never lets a malformed or empty token in.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "server/credentials.h"

namespace {
void Check(bool condition) {
  if (!condition) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<std::shared_ptr<const topos::server::Credentials>> credentials =
      topos::server::Credentials::Parse(text);
  if (!credentials.ok()) {
    Check(credentials.status().code() == absl::StatusCode::kInvalidArgument);
    return 0;
  }
  const topos::server::Credentials& c = **credentials;
  for (std::string_view token : {std::string_view(""), std::string_view("."),
                                 std::string_view("t1."), std::string_view("t1")}) {
    Check(c.FindByToken(token) == nullptr);
  }
  // The input's last line, as a token, a subject and a map id.
  const std::string_view tail = text.substr(text.rfind('\n') == std::string_view::npos
                                                ? 0
                                                : text.rfind('\n') + 1);
  const topos::server::Principal* principal = c.FindByToken(tail);
  if (principal == nullptr) principal = c.FindByCertificateSubject(tail);
  if (principal != nullptr) {
    (void)topos::server::Allows(*principal, tail, topos::v1::ROLE_READ);
    (void)topos::server::HoldsAnywhere(*principal, topos::v1::ROLE_ADMIN);
  }
  return 0;
}
