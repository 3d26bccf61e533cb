// bench/lib/capacity_search.h: the doubling-then-bisection search over a
// fake probe with a known threshold, and the sustain criteria on made-up
// load results (the real runs are in loadgen_paced_test.cc).
#include "bench/lib/capacity_search.h"

#include <cmath>
#include <map>
#include <set>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "gtest/gtest.h"

namespace topos::bench {
namespace {

TEST(FindCapacityTest, FindsEveryThresholdWithinTheProbeBound) {
  for (int max_robots = 1; max_robots <= 40; ++max_robots) {
    for (int threshold = 0; threshold <= max_robots + 2; ++threshold) {
      std::set<int> probed;
      absl::StatusOr<CapacityResult> result =
          FindCapacity(max_robots, /*attempts=*/1, [&](int robots) -> absl::StatusOr<bool> {
            EXPECT_GE(robots, 1);
            EXPECT_LE(robots, max_robots);
            EXPECT_TRUE(probed.insert(robots).second) << robots << " probed twice";
            return robots <= threshold;
          });
      ASSERT_TRUE(result.ok()) << result.status();
      EXPECT_EQ(result->capacity_robots, std::min(threshold, max_robots))
          << "max " << max_robots << ", threshold " << threshold;
      const int bound = 2 * static_cast<int>(std::ceil(std::log2(max_robots))) + 1;
      EXPECT_LE(static_cast<int>(result->probes.size()), bound) << max_robots;
      // Every recorded probe says what the fake probe said.
      for (const CapacityProbe& p : result->probes) {
        EXPECT_EQ(p.sustained, p.robots <= threshold);
      }
    }
  }
}

TEST(FindCapacityTest, DoublesThenBisects) {
  absl::StatusOr<CapacityResult> result =
      FindCapacity(256, /*attempts=*/1, [](int robots) -> absl::StatusOr<bool> { return robots <= 37; });
  ASSERT_TRUE(result.ok());
  std::vector<int> order;
  for (const CapacityProbe& p : result->probes) order.push_back(p.robots);
  EXPECT_EQ(order, (std::vector<int>{1, 2, 4, 8, 16, 32, 64, 48, 40, 36, 38, 37}));
  EXPECT_EQ(result->capacity_robots, 37);
}

TEST(FindCapacityTest, AProbeErrorEndsTheSearch) {
  int calls = 0;
  absl::StatusOr<CapacityResult> result = FindCapacity(64, /*attempts=*/2, [&](int robots) -> absl::StatusOr<bool> {
    ++calls;
    if (robots == 4) return absl::UnavailableError("server gone");
    return true;
  });
  EXPECT_EQ(result.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(calls, 3);
  EXPECT_EQ(FindCapacity(0, 1, [](int) -> absl::StatusOr<bool> { return true; }).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FindCapacity(8, 0, [](int) -> absl::StatusOr<bool> { return true; }).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// Rule 1's second attempt: a count that fails once (a neighbour's stall)
// and holds when probed again does not end the doubling; a count that fails
// every attempt does, and each attempt is recorded.
TEST(FindCapacityTest, AFailureIsTakenOnlyAfterEveryAttemptFailed) {
  std::map<int, int> calls;
  absl::StatusOr<CapacityResult> result =
      FindCapacity(256, /*attempts=*/2, [&](int robots) -> absl::StatusOr<bool> {
        const int call = ++calls[robots];
        if (robots == 4 && call == 1) return false;  // one noisy probe
        return robots <= 20;
      });
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->capacity_robots, 20);
  EXPECT_EQ(calls[4], 2);
  EXPECT_EQ(calls[32], 2);  // failed twice: the bisection starts below it
  EXPECT_EQ(calls[21], 2);
  EXPECT_EQ(calls[20], 1);
  std::vector<std::pair<int, bool>> order;
  for (const CapacityProbe& p : result->probes) order.push_back({p.robots, p.sustained});
  const std::vector<std::pair<int, bool>> expected = {
      {1, true},  {2, true},   {4, false},  {4, true},   {8, true},   {16, true},  {32, false},
      {32, false}, {24, false}, {24, false}, {20, true}, {22, false}, {22, false}, {21, false},
      {21, false}};
  EXPECT_EQ(order, expected);
}

LoadResult Clean() {
  LoadResult load;
  load.frames_sent = 200;
  load.frame_results = 200;
  load.latency_p99_ms = 40.0;
  load.late_frames = 2;
  return load;
}

TEST(SustainedTest, EachCriterionAlone) {
  SustainCriteria criteria;  // p99 < 100 ms, late <= 1 %
  std::string why;
  EXPECT_TRUE(Sustained(Clean(), criteria, &why)) << why;
  EXPECT_EQ(why, "");

  LoadResult slow = Clean();
  slow.latency_p99_ms = 100.0;
  EXPECT_FALSE(Sustained(slow, criteria, &why));
  EXPECT_NE(why.find("p99"), std::string::npos) << why;

  LoadResult late = Clean();
  late.late_frames = 3;
  EXPECT_FALSE(Sustained(late, criteria, &why));
  EXPECT_NE(why.find("late"), std::string::npos) << why;

  LoadResult refused = Clean();
  refused.frame_errors = 1;
  refused.errors_by_code["RESOURCE_EXHAUSTED"] = 1;
  EXPECT_FALSE(Sustained(refused, criteria, &why));

  LoadResult failed_stream = Clean();
  failed_stream.failed_streams = 1;
  failed_stream.errors_by_code["DEADLINE_EXCEEDED"] = 1;
  EXPECT_FALSE(Sustained(failed_stream, criteria, &why));

  LoadResult lost = Clean();
  lost.frame_results = 199;
  EXPECT_FALSE(Sustained(lost, criteria, &why));
  EXPECT_NE(why.find("199"), std::string::npos) << why;

  EXPECT_FALSE(Sustained(LoadResult(), criteria, &why));  // nothing sent
}

}  // namespace
}  // namespace topos::bench
