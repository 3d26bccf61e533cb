// topos-crashloop: the seeded crash loop (bench/lib/crash_loop.h). Robots
// stream to a real topos-server on a scratch data directory while it is
// SIGKILLed --kills times at seeded random moments, each restart checked for
// anything acknowledged or announced that was lost.
//
//   topos-crashloop --server build/bin/topos-server --kills 200 --seed 7 [--json]
//   topos-crashloop --server build/bin/topos-server --kills 60 --kill-in-background-jobs
//
// --kill-in-background-jobs gives the server 64 KiB memtables and an L0
// compaction trigger of 2, and sends each kill while RocksDB is flushing or
// compacting (RELIABILITY.md §13.11).
//
// Exit status: 0 when nothing was lost (no violation), 1 when something
// was, 2 when the loop could not run. Arguments are parsed with CLI11.
#include <stdlib.h>

#include <filesystem>
#include <iostream>
#include <string>

#include "CLI/CLI.hpp"
#include "bench/lib/crash_loop.h"

int main(int argc, char** argv) {
  topos::bench::CrashLoopOptions options;
  std::string data_dir;
  bool json = false;
  bool no_admin = false;
  bool no_check = false;
  bool in_jobs = false;
  CLI::App app{"Kill topos-server with SIGKILL at seeded random moments under real robot "
               "streams; check after every restart that nothing acknowledged was lost."};
  app.add_option("--server", options.server_binary, "the topos-server binary")->required();
  app.add_option("--data-dir", data_dir,
                 "the server's data directory (default: a fresh one under $TMPDIR, removed "
                 "after a run that lost nothing)");
  app.add_option("--seed", options.seed, "kill delays, routes and admin choices (default 1)");
  app.add_option("--kills", options.kills, "SIGKILLs (default 20)")->check(CLI::PositiveNumber);
  app.add_option("--shared-robots", options.shared_robots,
                 "robots on the shared map (default 3)");
  app.add_option("--solo-robots", options.solo_robots,
                 "robots with a map of their own each (default 2)");
  app.add_option("--min-kill-delay-ms", options.min_kill_delay_ms, "default 150");
  app.add_option("--max-kill-delay-ms", options.max_kill_delay_ms, "default 1500");
  app.add_flag("--no-admin", no_admin, "no ExportMap / ImportMap / DeleteMap during the rounds");
  app.add_flag("--no-check-data-dir", no_check,
               "do not run topos-server --check-data-dir between kill and restart");
  app.add_flag("--kill-in-background-jobs", in_jobs,
               "64 KiB memtables, L0 trigger 2, and each kill sent while the RocksDB LOG shows "
               "a flush or compaction running");
  app.add_flag("--json", json, "print the report as one JSON object");
  CLI11_PARSE(app, argc, argv);
  options.admin = !no_admin;
  options.check_data_dir = !no_check;
  if (in_jobs) {
    options.kill_during_background_jobs = true;
    for (const char* flag : {"--rocksdb-write-buffer-bytes", "65536",
                             "--rocksdb-level0-compaction-trigger", "2"}) {
      options.server_flags.push_back(flag);
    }
  }

  bool scratch = false;
  if (data_dir.empty()) {
    const char* tmp = getenv("TMPDIR");
    std::string pattern = std::string(tmp != nullptr ? tmp : "/tmp") + "/topos-crashloop-XXXXXX";
    if (mkdtemp(pattern.data()) == nullptr) {
      std::cerr << "topos-crashloop: cannot create a scratch directory\n";
      return 2;
    }
    data_dir = pattern;
    scratch = true;
  }
  options.data_dir = data_dir + "/db";
  if (!json) options.log = [](const std::string& line) { std::cout << line << std::endl; };

  absl::StatusOr<topos::bench::CrashLoopReport> report = topos::bench::RunCrashLoop(options);
  if (!report.ok()) {
    std::cerr << "topos-crashloop: " << report.status() << " (data in " << data_dir << ")\n";
    return 2;
  }
  if (json) {
    std::cout << topos::bench::CrashLoopReportJson(*report) << std::endl;
  } else {
    std::cout << "seed " << report->seed << ": " << report->kills << " kills, "
              << report->restarts << " restarts (kills during ExportMap "
              << report->kills_during_export << ", ImportMap " << report->kills_during_import
              << ", DeleteMap " << report->kills_during_delete;
    if (in_jobs) {
      std::cout << "; inside a flush " << report->kills_in_flush << ", a compaction "
                << report->kills_in_compaction << ", neither " << report->kills_outside_jobs
                << "; RocksDB started " << report->flushes_started << " flushes, "
                << report->compactions_started << " compactions";
    }
    std::cout << "); sessions opened "
              << report->sessions_opened << ", resumed " << report->sessions_resumed
              << "; frames sent " << report->frames_sent << ", acknowledged "
              << report->frames_acknowledged << ", resent and checked "
              << report->resent_frames_checked << "; places announced "
              << report->places_announced << ", place checks " << report->place_checks
              << "; imports " << report->imports_acknowledged << ", deletes "
              << report->deletes_acknowledged << "; data-dir checks " << report->data_dir_checks
              << "; lost or inconsistent: " << report->violations.size() << "\n";
    for (const std::string& violation : report->violations) std::cout << "  " << violation << "\n";
  }
  if (!report->violations.empty()) {
    std::cerr << "topos-crashloop: data kept in " << data_dir << "\n";
    return 1;
  }
  if (scratch) std::filesystem::remove_all(data_dir);
  return 0;
}
