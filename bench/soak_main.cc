// topos-soak: a bounded soak of one topos-server process with a flat-RSS
// verdict (bench/lib/soak.h; `make soak`, results in RELIABILITY.md §13).
//
//   topos-soak --spawn-server build/bin/topos-server --data-dir DIR
//              [--seconds 1200] [--cycle 30] [--robots 4] [--fps 5]
//              [--stalled-readers 4] [--idle-robots 2] [--sample 5]
//              [--warmup 180] [--max-growth-mib 16] [--width 320 --height 240]
//              [--server-flag=--worker-threads=2 ...]
//
// Starts topos-server on loopback, runs the soak's cycles against it (paced
// robots in maps made and deleted each cycle, stalled readers, idle robots
// that reconnect and resume) while sampling its RSS, then prints the curve
// (one Markdown row per minute) and one JSON line. Exit status 0 when, after
// the warm-up, the last third's peak RSS is at most --max-growth-mib above
// the first third's and no frame, stream, resume or delete failed; 1
// otherwise; 2 when the run could not be made. Arguments are parsed with
// CLI11.
#include <cstdio>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "bench/lib/load_generator.h"
#include "bench/lib/soak.h"
#include "bench/lib/spawned_server.h"

int main(int argc, char** argv) {
  CLI::App app{"Soak: a bounded mixed load on topos-server while its RSS is sampled"};
  std::string server_binary, data_dir;
  std::string gardens_point = TOPOS_DATA_DIR "/GardensPointWalking";
  std::vector<std::string> server_flags;
  int width = 320, height = 240;
  topos::bench::SoakOptions options;
  app.add_option("--spawn-server", server_binary, "topos-server binary to start")->required();
  app.add_option("--data-dir", data_dir, "its data directory (a fresh one)")->required();
  app.add_option("--seconds", options.seconds, "length of the run (default 1200)");
  app.add_option("--cycle", options.cycle_s, "seconds per cycle (default 30)");
  app.add_option("--robots", options.robots, "paced robots per cycle (default 4)");
  app.add_option("--fps", options.fps, "frames/s per paced robot (default 5)");
  app.add_option("--stalled-readers", options.stalled_readers, "stalled readers per cycle (4)");
  app.add_option("--stall-frame-bytes", options.stall_frame_bytes, "their frame size (64 KiB)");
  app.add_option("--stall-hold", options.stall_hold_s, "seconds they stay stalled (5)");
  app.add_option("--idle-robots", options.idle_robots, "idle robots that resume each cycle (2)");
  app.add_option("--sample", options.sample_s, "seconds between RSS samples (default 5)");
  app.add_option("--warmup", options.warmup_s, "seconds before the fit starts (default 180)");
  app.add_option("--max-growth-mib", options.max_growth_mib,
                 "bound on the rise of the peak RSS after the warm-up (default 16)");
  app.add_option("--width", width, "paced frames' width (default 320)")
      ->check(CLI::Range(16, 4096));
  app.add_option("--height", height, "paced frames' height (default 240)")
      ->check(CLI::Range(16, 4096));
  app.add_option("--gardens-point", gardens_point,
                 "GardensPointWalking folder for real frames (synthetic frames without it)");
  app.add_option("--server-flag", server_flags, "a flag for topos-server (repeatable)");
  CLI11_PARSE(app, argc, argv);
  options.target = "127.0.0.1:0";  // the spawned server's, below
  options.server_pid = 1;
  if (absl::Status s = options.Validate(); !s.ok()) {
    std::fprintf(stderr, "topos-soak: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  std::string source;
  auto jpegs = topos::bench::LoadFrames(gardens_point, 200, width, height, &source);
  if (!jpegs.ok()) {
    std::fprintf(stderr, "topos-soak: %s\n", jpegs.status().ToString().c_str());
    return 2;
  }
  auto server = topos::bench::SpawnedServer::Start(server_binary, data_dir, server_flags);
  if (!server.ok()) {
    std::fprintf(stderr, "topos-soak: %s\n", server.status().ToString().c_str());
    return 2;
  }
  options.target = (*server)->target();
  options.server_pid = (*server)->pid();
  auto result = topos::bench::RunSoak(options, *jpegs);
  if (!result.ok()) {
    std::fprintf(stderr, "topos-soak: %s\n", result.status().ToString().c_str());
    return 2;
  }
  std::printf("frames: %s\n\n| t (s) | server RSS (MiB) |\n|---|---|\n", source.c_str());
  double next_row_s = 0.0;
  for (const topos::bench::RssSample& s : result->samples) {
    if (s.t_s + 1e-6 < next_row_s && &s != &result->samples.back()) continue;
    std::printf("| %.0f | %.1f |\n", s.t_s, s.rss_kb / 1024.0);
    next_row_s = s.t_s + 60.0;
  }
  const bool clean = result->frame_errors == 0 && result->failed_streams == 0 &&
                     result->frame_results == result->frames_sent && result->idle_failed == 0 &&
                     result->maps_not_deleted == 0;
  std::printf(
      "\n{\"cycles\":%d,\"frames_sent\":%lld,\"frame_results\":%lld,\"frame_errors\":%lld,"
      "\"failed_streams\":%d,\"stalled_opened\":%d,\"stalled_ended_early\":%d,"
      "\"idle_resumed\":%d,\"idle_failed\":%d,\"maps_not_deleted\":%d,\"samples\":%zu,"
      "\"peak_growth_mib\":%.2f,\"slope_mib_per_min\":%.3f,\"max_growth_mib\":%.1f,"
      "\"held\":%s,\"clean\":%s}\n",
      result->cycles, static_cast<long long>(result->frames_sent),
      static_cast<long long>(result->frame_results), static_cast<long long>(result->frame_errors),
      result->failed_streams, result->stalled_opened, result->stalled_ended_early,
      result->idle_resumed, result->idle_failed, result->maps_not_deleted, result->samples.size(),
      result->peak_growth_mib, result->slope_mib_per_min, options.max_growth_mib,
      result->held ? "true" : "false", clean ? "true" : "false");
  if (!result->first_failure.empty()) {
    std::fprintf(stderr, "topos-soak: first failure: %s\n", result->first_failure.c_str());
  }
  return result->held && clean ? 0 : 1;
}
