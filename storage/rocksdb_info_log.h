// The RocksDB info LOG of a data directory, written line by line.
//
// RocksDB's own logger (7.8) buffers LOG lines in the process and writes
// them when a background job ends or every 5 s, so a crash loses the last
// lines: the ones that say what RocksDB was doing when it died. This logger
// writes each line with one write(2) on an O_APPEND file, so after a
// SIGKILL the LOG ends with the last line RocksDB logged, and another
// process can follow flushes and compactions as they start and finish
// (bench/lib/rocksdb_job_watch.h, RELIABILITY.md §13.11).
//
// Like RocksDB's, OpenInfoLog renames an existing LOG to LOG.old.<micros>;
// RocksDB deletes old ones beyond DBOptions::keep_log_file_num.
//
// Thread-safe: Logv may be called from any thread (one write per line).
#ifndef TOPOS_STORAGE_ROCKSDB_INFO_LOG_H_
#define TOPOS_STORAGE_ROCKSDB_INFO_LOG_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "rocksdb/env.h"

namespace topos::storage {

// Opens `db_dir`/LOG for RocksDB's DBOptions::info_log; `db_dir` must exist.
absl::StatusOr<std::shared_ptr<rocksdb::Logger>> OpenInfoLog(const std::string& db_dir);

}  // namespace topos::storage

#endif  // TOPOS_STORAGE_ROCKSDB_INFO_LOG_H_
