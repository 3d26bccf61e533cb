// RocksDbJobWatch: the flushes and compactions a running RocksDB has started
// and not yet finished, read from the info LOG it writes in its directory
// (`<db>/LOG`). RocksDB's event logger writes one EVENT_LOG_v1 line as a job
// starts ({"job": 7, "event": "flush_started", ...}, "compaction_started")
// and another after the job installed its result in the MANIFEST
// ("flush_finished", "compaction_finished"); a job with the first and not
// the second is in progress, or was cut by a crash.
//
// For the crash loop (bench/lib/crash_loop.h), from another process: it only
// reads the file. topos-server writes each LOG line as RocksDB logs it
// (storage/rocksdb_info_log.h), so what the file shows after a SIGKILL is
// what RocksDB had done: a job with "started" and no "finished" was cut.
// (RocksDB's own logger holds lines in memory until a job ends, and a
// SIGKILL loses them.) Flushes and compactions of 64 KiB memtables take
// 4-25 ms on this machine's disk; the watch polls every millisecond.
//
// A new LOG (RocksDB renames the old one to LOG.old.* when it opens the DB)
// needs a new watch. Not thread-safe.
#ifndef TOPOS_BENCH_LIB_ROCKSDB_JOB_WATCH_H_
#define TOPOS_BENCH_LIB_ROCKSDB_JOB_WATCH_H_

#include <chrono>
#include <cstdint>
#include <set>
#include <string>

namespace topos::bench {

class RocksDbJobWatch {
 public:
  // Watches `db_dir`/LOG from its start. A missing LOG reads as empty.
  explicit RocksDbJobWatch(const std::string& db_dir);

  // Reads what the LOG gained since the last call (whole lines only).
  void Poll();

  // Polls every millisecond until a flush or compaction is running or
  // `timeout` has passed; true when one is running.
  bool WaitForRunningJob(std::chrono::milliseconds timeout);

  // As of the last Poll: the job ids started and not finished.
  const std::set<int64_t>& running_flushes() const { return running_flushes_; }
  const std::set<int64_t>& running_compactions() const { return running_compactions_; }
  bool busy() const { return !running_flushes_.empty() || !running_compactions_.empty(); }
  // Jobs started since the LOG began.
  int flushes_started() const { return flushes_started_; }
  int compactions_started() const { return compactions_started_; }

 private:
  void ParseLine(const std::string& line);

  std::string log_path_;
  uint64_t offset_ = 0;   // bytes of the LOG read so far
  std::string partial_;   // the last line read, when it had no newline yet
  std::set<int64_t> running_flushes_;
  std::set<int64_t> running_compactions_;
  int flushes_started_ = 0;
  int compactions_started_ = 0;
};

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_ROCKSDB_JOB_WATCH_H_
