// CheckDataDir: an offline consistency check of a stopped server's data
// directory (`topos-server --check-data-dir DIR`), for operators after a
// crash and for the crash loop (bench/lib/crash_loop.h) after every kill.
//
// For every map: the map loads as the server would load it (every record
// parses and the place tree, its one-class models and the places agree:
// MapRuntime::Load); the Map resource's place_count is the number of place
// records; every place event and every thumbnail names a stored place, and
// every thumbnail is a bounded JPEG record; every session record and session
// frame record parses, and every frame record belongs to a stored session.
//
// Opens the store itself, so it refuses (FAILED_PRECONDITION) while a server
// holds the directory. Thread-compatible: one call at a time per directory.
#ifndef TOPOS_SERVER_DATA_DIR_CHECK_H_
#define TOPOS_SERVER_DATA_DIR_CHECK_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace topos::server {

struct DataDirReport {
  int maps = 0;
  int64_t places = 0;
  int64_t events = 0;
  int64_t sessions = 0;
  int64_t session_frames = 0;
  // One line per map: what was found.
  std::vector<std::string> map_lines;
  // Every inconsistency, naming the map and record; empty when all agree.
  std::vector<std::string> problems;
};

// NOT_FOUND when there is no store at `path`; the store's error when it
// cannot be opened (e.g. FAILED_PRECONDITION while a server runs on it).
absl::StatusOr<DataDirReport> CheckDataDir(const std::string& path);

}  // namespace topos::server

#endif  // TOPOS_SERVER_DATA_DIR_CHECK_H_
