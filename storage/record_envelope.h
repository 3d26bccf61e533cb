// The envelope around every value the store writes: a format byte and a
// CRC-32C of the payload, so a truncated or garbled value is detected on read
// (RocksDB's own block checksums cannot see a bad value that was written
// whole).
//
// Layout: [0x01][crc32c(payload), 4 bytes little-endian][payload].
//
// Pure functions; thread-safe.
#ifndef TOPOS_STORAGE_RECORD_ENVELOPE_H_
#define TOPOS_STORAGE_RECORD_ENVELOPE_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace topos::storage {

// Wraps `payload` in an envelope.
std::string SealRecord(std::string_view payload);

// The payload of `sealed`, or DATA_LOSS naming `what` (e.g. "place 3 of map
// x") when the value is too short, has an unknown format byte or a wrong
// checksum.
absl::StatusOr<std::string_view> OpenRecord(std::string_view sealed, const std::string& what);

}  // namespace topos::storage

#endif  // TOPOS_STORAGE_RECORD_ENVELOPE_H_
