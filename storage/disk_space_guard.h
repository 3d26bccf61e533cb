// DiskSpaceGuard: refuses a store's writes while the filesystem of its data
// directory has less than a reserve free, so a full disk is a clean refusal
// (RESOURCE_EXHAUSTED, nothing written) instead of a RocksDB write that
// fails half-way. Writes resume by themselves once space returns.
//
// Why not let RocksDB fail: the RocksDB 7.8 of Debian 12 is built with
// assertions, and a write after a failed WAL write aborts the process
// (WritableFileWriter::AssertFalseAndGetStatusForPrevError; upstream stopped
// writing to the WAL after an error in RocksDB 9.1, facebook/rocksdb#12448).
// The reserve also leaves room for RocksDB's own flushes and compactions.
// A disk filled by another process between the check and the write can
// still reach RocksDB; the reserve makes that window a race against a whole
// reserve's worth of writes, not against one batch.
//
// Thread-safe (statvfs on each call; no state).
#ifndef TOPOS_STORAGE_DISK_SPACE_GUARD_H_
#define TOPOS_STORAGE_DISK_SPACE_GUARD_H_

#include <cstdint>
#include <string>
#include <utility>

#include "absl/status/status.h"

namespace topos::storage {

class DiskSpaceGuard {
 public:
  // `min_free_bytes` 0 turns the guard off.
  DiskSpaceGuard(std::string path, uint64_t min_free_bytes)
      : path_(std::move(path)), min_free_bytes_(min_free_bytes) {}

  // OK when at least `min_free_bytes * fraction` bytes are free (deletes,
  // which free space, pass with half the reserve); RESOURCE_EXHAUSTED naming
  // the free bytes and the reserve otherwise. A statvfs failure is not a
  // reason to refuse: OK.
  absl::Status Check(double fraction = 1.0) const;

  uint64_t min_free_bytes() const { return min_free_bytes_; }

 private:
  const std::string path_;
  const uint64_t min_free_bytes_;
};

}  // namespace topos::storage

#endif  // TOPOS_STORAGE_DISK_SPACE_GUARD_H_
