// CRC-32C (Castagnoli), the checksum of stored records and map archives.
//
// Pure functions; thread-safe.
#ifndef TOPOS_STORAGE_CRC32C_H_
#define TOPOS_STORAGE_CRC32C_H_

#include <cstdint>
#include <string_view>

namespace topos::storage {

// Extends `crc` (the CRC-32C of some prefix, 0 for none) with `data`.
// Crc32cExtend(Crc32cExtend(0, a), b) == Crc32c(a + b). Uses the CPU's
// crc32 instruction where there is one (x86-64 with SSE4.2).
uint32_t Crc32cExtend(uint32_t crc, std::string_view data);

// The same CRC one table step per byte, on any CPU: the plain reference
// Crc32cExtend is tested against.
uint32_t Crc32cExtendPortable(uint32_t crc, std::string_view data);

// The CRC-32C of `data`. Crc32c("123456789") == 0xE3069283.
inline uint32_t Crc32c(std::string_view data) { return Crc32cExtend(0, data); }

}  // namespace topos::storage

#endif  // TOPOS_STORAGE_CRC32C_H_
