// The seeded crash loop: real topos-server processes on one data directory,
// killed with SIGKILL at random moments while robots stream to them, and
// checked after every restart for anything an acknowledgement or an event
// promised and the restarted server forgot.
//
// Each round starts the server on the directory, runs every robot and the
// admin client against it, SIGKILLs it after a seeded random delay, runs
// `topos-server --check-data-dir` on the directory (when `check_data_dir`),
// restarts it and checks through the API:
//  - every session resumes, and its last processed sequence number is at
//    least the robot's last acknowledgement and at most what it sent;
//  - resent frames (the robot resends from a few frames before its last
//    acknowledgement) are DUPLICATE exactly up to that stored position;
//  - every place whose PlaceLearned reached a robot exists, and its first
//    members are the sequence numbers of the subplace it was learned from;
//  - a map's frame_count never decreases, and covers every acknowledged
//    frame;
//  - a map whose ImportMap returned exists with the archive's place count,
//    a map whose DeleteMap returned is gone, and one whose call was cut by
//    the kill is either complete or absent.
// Robots: `shared_robots` robots on map "shared" (they walk overlapping
// places, so the map both learns and recognises) and `solo_robots` robots on
// maps of their own, with synthetic precomputed descriptors. A robot whose
// run ends opens a new session and walks again.
//
// With `kill_during_background_jobs` each kill waits, after its delay, for
// RocksDB to be flushing a memtable or compacting (its LOG says so,
// bench/lib/rocksdb_job_watch.h) and lands inside that job; give the server
// small memtables (--rocksdb-write-buffer-bytes) so that jobs are frequent.
//
// The kill moments, robot routes and admin choices come from `seed`; thread
// scheduling does not, so two runs with one seed kill at the same delays but
// not necessarily at the same frames.
//
// Not thread-safe: one call at a time per data directory.
#ifndef TOPOS_BENCH_LIB_CRASH_LOOP_H_
#define TOPOS_BENCH_LIB_CRASH_LOOP_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace topos::bench {

struct CrashLoopOptions {
  // The topos-server binary; it is started with --listen 127.0.0.1:0.
  std::string server_binary;
  // The server's data directory (created by the first start).
  std::string data_dir;
  uint64_t seed = 1;
  // SIGKILLs (rounds); the loop ends with a SIGTERM and a last check.
  int kills = 20;
  int shared_robots = 3;
  int solo_robots = 2;
  // Export the shared map, import copies, delete older copies, during the
  // rounds (so kills land in ImportMap, DeleteMap and ExportMap too).
  bool admin = true;
  // Each kill comes after a delay drawn uniformly from [min, max] ms after
  // the server announced its port; one round in five uses [0, min] instead
  // (a kill during start-up and session resumption).
  int min_kill_delay_ms = 150;
  int max_kill_delay_ms = 1500;
  // Run `server_binary --check-data-dir DIR` between each kill and restart.
  bool check_data_dir = true;
  // Extra flags for every server start (e.g. --worker-threads 2).
  std::vector<std::string> server_flags = {"--worker-threads", "2"};
  // After the delay, send the kill as soon as the data directory's RocksDB
  // LOG shows a flush or compaction started and not finished; when none
  // starts within `background_job_wait_ms`, kill anyway.
  bool kill_during_background_jobs = false;
  int background_job_wait_ms = 3000;
  // Progress lines (one per round); may be empty.
  std::function<void(const std::string&)> log;
};

struct CrashLoopReport {
  uint64_t seed = 0;
  int kills = 0;
  int restarts = 0;
  // Rounds in which the kill came while that operation was in flight.
  int kills_during_import = 0;
  int kills_during_delete = 0;
  int kills_during_export = 0;
  // With kill_during_background_jobs: kills after which the LOG shows a
  // flush / a compaction started and never finished (a kill inside both
  // counts in both), and kills that cut neither (no job started in time,
  // or it finished between the look and the kill). Flushes and compactions
  // RocksDB started over all rounds.
  int kills_in_flush = 0;
  int kills_in_compaction = 0;
  int kills_outside_jobs = 0;
  int64_t flushes_started = 0;
  int64_t compactions_started = 0;
  // Sessions resumed after a kill / opened new.
  int sessions_resumed = 0;
  int sessions_opened = 0;
  // Frames sent (resends included), acknowledged (highest per session, summed).
  int64_t frames_sent = 0;
  int64_t frames_acknowledged = 0;
  // Resent frames checked against the stored position.
  int64_t resent_frames_checked = 0;
  // Place checks after restarts (one per announced place per restart), and
  // distinct places announced to robots.
  int64_t place_checks = 0;
  int64_t places_announced = 0;
  int imports_acknowledged = 0;
  int deletes_acknowledged = 0;
  int data_dir_checks = 0;
  // Everything lost or inconsistent, one line each (the goal: none).
  std::vector<std::string> violations;
};

// UNAVAILABLE / NOT_FOUND when the server cannot be started; the findings
// are in the report, not the status.
absl::StatusOr<CrashLoopReport> RunCrashLoop(const CrashLoopOptions& options);

// The report as one JSON object (keys as the field names).
std::string CrashLoopReportJson(const CrashLoopReport& report);

// Runs argv[0] with `argv` as a child, its stdout and stderr appended to
// `output`; its wait status (as from waitpid), or -1 when it cannot start.
int RunAndCapture(const std::vector<std::string>& argv, std::string* output);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_CRASH_LOOP_H_
