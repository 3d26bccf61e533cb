#include "storage/record_envelope.h"

#include <cstdint>

#include "absl/strings/str_cat.h"
#include "storage/crc32c.h"

namespace topos::storage {
namespace {

constexpr char kFormatV1 = 0x01;
constexpr size_t kHeaderSize = 5;

}  // namespace

std::string SealRecord(std::string_view payload) {
  const uint32_t crc = Crc32c(payload);
  std::string sealed;
  sealed.reserve(kHeaderSize + payload.size());
  sealed.push_back(kFormatV1);
  for (int i = 0; i < 4; ++i) sealed.push_back(static_cast<char>((crc >> (8 * i)) & 0xFFu));
  sealed.append(payload);
  return sealed;
}

absl::StatusOr<std::string_view> OpenRecord(std::string_view sealed, const std::string& what) {
  if (sealed.size() < kHeaderSize) {
    return absl::DataLossError(
        absl::StrCat("stored ", what, " is truncated (", sealed.size(), " bytes)"));
  }
  if (sealed[0] != kFormatV1) {
    return absl::DataLossError(absl::StrCat("stored ", what, " has unknown record format ",
                                            static_cast<int>(static_cast<uint8_t>(sealed[0]))));
  }
  uint32_t stored_crc = 0;
  for (int i = 0; i < 4; ++i) {
    stored_crc |= static_cast<uint32_t>(static_cast<uint8_t>(sealed[1 + i])) << (8 * i);
  }
  std::string_view payload = sealed.substr(kHeaderSize);
  if (Crc32c(payload) != stored_crc) {
    return absl::DataLossError(absl::StrCat("stored ", what, " is corrupt (checksum mismatch)"));
  }
  return payload;
}

}  // namespace topos::storage
