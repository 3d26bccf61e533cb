// A stored value as RocksDB hands it back: storage/record_envelope.h's
// OpenRecord on arbitrary bytes, and sealing round trips.
//
// Invariants: an opened payload re-seals to the same bytes; any payload
// sealed opens to itself.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "storage/record_envelope.h"

namespace {
void Check(bool condition) {
  if (!condition) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<std::string_view> opened = topos::storage::OpenRecord(bytes, "fuzz record");
  if (opened.ok()) {
    Check(topos::storage::SealRecord(*opened) == bytes);
  } else {
    Check(opened.status().code() == absl::StatusCode::kDataLoss);
  }
  const std::string sealed = topos::storage::SealRecord(bytes);
  absl::StatusOr<std::string_view> reopened = topos::storage::OpenRecord(sealed, "fuzz record");
  Check(reopened.ok() && *reopened == bytes);
  return 0;
}
