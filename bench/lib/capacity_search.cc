#include "bench/lib/capacity_search.h"

#include <algorithm>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace topos::bench {

bool Sustained(const LoadResult& load, const SustainCriteria& criteria, std::string* why) {
  std::string reason;
  if (load.frames_sent == 0) {
    reason = "no frame was sent";
  } else if (!load.errors_by_code.empty() || load.frame_errors > 0 || load.failed_streams > 0) {
    reason =
        absl::StrCat(load.frame_errors, " frame errors, ", load.failed_streams, " failed streams");
  } else if (load.frame_results != load.frames_sent) {
    reason = absl::StrCat(load.frame_results, " results for ", load.frames_sent, " frames sent");
  } else if (!(load.latency_p99_ms < criteria.max_p99_ms)) {
    reason = absl::StrCat("p99 ", load.latency_p99_ms, " ms >= ", criteria.max_p99_ms, " ms");
  } else if (load.late_frames > criteria.max_late_fraction * load.frames_sent) {
    reason = absl::StrCat(load.late_frames, " late frames of ", load.frames_sent, " > ",
                          100.0 * criteria.max_late_fraction, " %");
  }
  if (why != nullptr) *why = reason;
  return reason.empty();
}

absl::StatusOr<CapacityResult> FindCapacity(
    int max_robots, int attempts, const std::function<absl::StatusOr<bool>(int robots)>& probe) {
  if (max_robots < 1) {
    return absl::InvalidArgumentError(absl::StrCat("max_robots is ", max_robots, "; >= 1 needed"));
  }
  if (attempts < 1) {
    return absl::InvalidArgumentError(absl::StrCat("attempts is ", attempts, "; >= 1 needed"));
  }
  CapacityResult result;
  // Rule 1: up to `attempts` probes of one count, until one holds.
  auto run = [&](int robots) -> absl::StatusOr<bool> {
    for (int attempt = 0; attempt < attempts; ++attempt) {
      absl::StatusOr<bool> sustained = probe(robots);
      if (!sustained.ok()) return sustained;
      result.probes.push_back({robots, *sustained});
      if (*sustained) return true;
    }
    return false;
  };
  // Rule 2: `sustained` is the largest N that held, `failed` the smallest
  // that did not (max_robots + 1: none yet).
  int sustained = 0;
  int failed = max_robots + 1;
  for (int robots = 1;; robots = std::min(2 * robots, max_robots)) {
    absl::StatusOr<bool> held = run(robots);
    if (!held.ok()) return held.status();
    if (!*held) {
      failed = robots;
      break;
    }
    sustained = robots;
    if (robots == max_robots) break;
  }
  // Rule 3.
  while (failed - sustained > 1 && failed <= max_robots) {
    const int robots = sustained + (failed - sustained) / 2;
    absl::StatusOr<bool> held = run(robots);
    if (!held.ok()) return held.status();
    (*held ? sustained : failed) = robots;
  }
  result.capacity_robots = sustained;  // rule 4
  return result;
}

}  // namespace topos::bench
