// Capacity search: the largest number of paced robots a server sustains,
// found with a bounded number of probe runs (topos-loadgen --find-capacity).
//
// Rules:
//   1. A probe runs N robots at the requested fps for a fixed time and is
//      *sustained* (Sustained()) when every frame sent got a result, no
//      frame or stream was refused (no gRPC error of any code), p99 latency
//      (from each frame's due time, bench/lib/load_generator.h) is below
//      the bound, and at most `max_late_fraction` of the frames were late.
//      A count is taken as *not* sustained only when `attempts` probes of it
//      in a row failed; one that holds once is sustained. On a shared host
//      one scheduling stall of a neighbour puts a single 300 ms frame in an
//      otherwise flat run and, with one attempt, ends the doubling there
//      (a shared-map search stopped at 3 robots whose 20 s run at 8 held
//      with p99 23 ms, BENCHMARKS.md). The cost: the result is a best of
//      `attempts`, an upper reading of a noisy server.
//   2. Doubling phase: N = 1, 2, 4, ... (the last clamped to max_robots)
//      until a probe is not sustained or max_robots was sustained.
//   3. Bisection between the largest sustained N and the smallest
//      unsustained one, until they are adjacent.
//   4. The result is the largest sustained N (0 when one robot is not).
// So at most attempts * (2 * ceil(log2(max_robots)) + 1) probes run. The search assumes
// capacity is monotone in N (a server that sustains N sustains N - 1); on a
// noisy host it is not quite, so the result is the largest N *found*
// sustained, and FindCapacity guarantees only that it was sustained and that
// result + 1 was probed and was not (or result == max_robots).
//
// Thread-safety: FindCapacity calls `probe` on the calling thread, one
// probe at a time.
#ifndef TOPOS_BENCH_LIB_CAPACITY_SEARCH_H_
#define TOPOS_BENCH_LIB_CAPACITY_SEARCH_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/lib/load_generator.h"

namespace topos::bench {

struct SustainCriteria {
  double max_p99_ms = 100.0;
  // Late frames (Write began more than one frame period after the frame was
  // due) allowed, as a fraction of the frames sent.
  double max_late_fraction = 0.01;
};

// Rule 1. `why` (optional) is set to the first reason a run is not
// sustained, or to "" when it is.
bool Sustained(const LoadResult& load, const SustainCriteria& criteria, std::string* why);

struct CapacityProbe {
  int robots = 0;
  bool sustained = false;
};

struct CapacityResult {
  int capacity_robots = 0;
  std::vector<CapacityProbe> probes;  // in the order they ran
};

// Rules 1-4. `probe(n)` runs n robots (1 <= n <= max_robots) and says
// whether they were sustained; its first error ends the search and is
// returned. INVALID_ARGUMENT when max_robots < 1 or attempts < 1.
absl::StatusOr<CapacityResult> FindCapacity(
    int max_robots, int attempts, const std::function<absl::StatusOr<bool>(int robots)>& probe);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_CAPACITY_SEARCH_H_
