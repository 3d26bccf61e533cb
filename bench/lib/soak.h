// Soak: a long, bounded mixed load on one topos-server process while its
// resident memory is sampled from /proc, to show that what a fleet does all
// day (robots come and go, maps are made and dropped, some robots stall or
// go quiet) does not make the server grow.
//
// The run is a sequence of cycles of `cycle_s` seconds. In each cycle, at
// the same time:
//   - `robots` paced robots (bench/lib/load_generator.h, a new connection
//     and session each cycle) stream frames at `fps` into maps of their own;
//   - `stalled_readers` robots send padded frames and never read an event
//     (bench/lib/stalled_readers.h) for `stall_hold_s`, then cancel;
//   - `idle_robots` robots reconnect to a map that lives for the whole run,
//     resume their session with its token (a fresh session the first time),
//     send nothing for the rest of the cycle, then cancel;
// and at the end of the cycle every map made in it is deleted. A sampler
// thread reads the server's RSS every `sample_s` seconds throughout.
//
// The verdict, over the samples taken after `warmup_s` (allocator arenas,
// caches and gRPC's pools fill up first): split them into thirds by time;
// the run holds when the highest RSS of the last third exceeds the highest
// of the first third by at most `max_growth_mib`. Peaks, not a line: the
// server's RSS is a sawtooth (it climbs for minutes, then the allocator
// gives memory back), which a fitted line reads as growth or as shrinkage
// depending on where the run ends; a leak raises every later peak. The
// least-squares slope is reported as well. Bounded in time (seconds, plus
// one cycle's drain).
//
// Thread-safety: RunSoak is reentrant; it joins every thread it starts.
#ifndef TOPOS_BENCH_LIB_SOAK_H_
#define TOPOS_BENCH_LIB_SOAK_H_

#include <sys/types.h>

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace topos::bench {

struct SoakOptions {
  // host:port of the server (loopback only) and its process id (for /proc).
  std::string target;
  pid_t server_pid = 0;
  double seconds = 1200.0;
  double cycle_s = 30.0;
  int robots = 4;
  double fps = 5.0;
  int stalled_readers = 4;
  int stall_frame_bytes = 64 << 10;
  double stall_hold_s = 5.0;
  int idle_robots = 2;
  double sample_s = 5.0;
  double warmup_s = 180.0;
  double max_growth_mib = 16.0;

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

struct RssSample {
  double t_s = 0.0;  // since the start of the run
  int64_t rss_kb = 0;
};

struct SoakResult {
  std::vector<RssSample> samples;
  int cycles = 0;
  int64_t frames_sent = 0;
  int64_t frame_results = 0;
  int64_t frame_errors = 0;
  int failed_streams = 0;  // paced robots' streams that did not end OK
  int stalled_opened = 0;  // stalled-reader streams opened, over all cycles
  int stalled_ended_early = 0;
  int idle_resumed = 0;  // idle robots' reconnects that resumed their session
  int idle_failed = 0;   // idle robots' reconnects that got no session
  int maps_not_deleted = 0;
  std::string first_failure;
  // After the warm-up: the last third's peak RSS minus the first third's,
  // and the least-squares line's slope.
  double peak_growth_mib = 0.0;
  double slope_mib_per_min = 0.0;
  bool held = false;  // peak_growth_mib <= max_growth_mib, >= 6 samples
};

// Runs the soak against options.target; `jpegs` are the paced robots'
// frames. An error only when the run could not be made (the server was
// unreachable, a map could not be created); what happened inside the run
// is in the result.
absl::StatusOr<SoakResult> RunSoak(const SoakOptions& options,
                                   const std::vector<std::string>& jpegs);

// The least-squares slope (kB per second) of the samples with t_s >= from_s;
// 0 with fewer than two.
double RssSlopeKbPerSecond(const std::vector<RssSample>& samples, double from_s);

// Of the samples with t_s >= from_s, split into thirds by time: the highest
// RSS of the last third minus the highest of the first (kB); 0 with fewer
// than three samples.
int64_t PeakGrowthKb(const std::vector<RssSample>& samples, double from_s);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_SOAK_H_
