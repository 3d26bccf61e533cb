// topos-loadgen's paced mode against a topos-server it spawns (real gRPC
// over loopback, a real RocksDB in a scratch directory): --json rows parsed
// back, and --find-capacity with tiny bounds. Outcomes only: the host is
// shared, so no latency figure is asserted (BENCHMARKS.md has those).
#include <unistd.h>

#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "google/protobuf/struct.pb.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "tests/client/cli_runner.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using google::protobuf::Struct;

std::string BinPath(const std::string& name) {
  return std::string(TOPOS_BINARY_DIR) + "/bin/" + name;
}

// Every line of `out`, each parsed as one JSON object.
std::vector<Struct> JsonLines(const std::string& out) {
  std::vector<Struct> objects;
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    Struct object;
    const auto status = google::protobuf::util::JsonStringToMessage(line, &object);
    EXPECT_TRUE(status.ok()) << "not one JSON object: " << line;
    objects.push_back(object);
  }
  return objects;
}

double Number(const Struct& object, const std::string& key) {
  const auto it = object.fields().find(key);
  EXPECT_NE(it, object.fields().end()) << key;
  return it == object.fields().end() ? -1.0 : it->second.number_value();
}

class LoadgenPacedTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* tool : {"topos-loadgen", "topos-server"}) {
      if (::access(BinPath(tool).c_str(), X_OK) != 0) {
        GTEST_SKIP() << BinPath(tool) << " is not built";
      }
    }
  }

  // A spawned server, small synthetic frames, one worker thread; then `extra`.
  CliResult Run(std::vector<std::string> extra) const {
    std::vector<std::string> args = {BinPath("topos-loadgen"),
                                     "--spawn-server",
                                     BinPath("topos-server"),
                                     "--data-dir",
                                     (scratch_.path() / "data").string(),
                                     "--width",
                                     "160",
                                     "--height",
                                     "120",
                                     "--worker-threads",
                                     "1",
                                     "--gardens-point",
                                     (scratch_.path() / "no-data").string(),
                                     "--json"};
    args.insert(args.end(), extra.begin(), extra.end());
    return RunProgram(args);
  }

  ScratchDir scratch_;
};

TEST_F(LoadgenPacedTest, JsonRowsCarryEveryKey) {
  // Two rows (1 and 2 robots) at 5 frames/s for 2 s; --seconds is --duration.
  CliResult run = Run({"--robots", "1,2", "--fps", "5", "--seconds", "2"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  std::vector<Struct> rows = JsonLines(run.out);
  ASSERT_EQ(rows.size(), 2u) << run.out;
  for (size_t i = 0; i < rows.size(); ++i) {
    const Struct& row = rows[i];
    for (const char* key :
         {"robots", "fps", "achieved_fps", "p50_ms", "p95_ms", "p99_ms", "max_ms", "errors",
          "late_frames", "server_cpu_ms_per_frame", "server_peak_rss_mib"}) {
      EXPECT_TRUE(row.fields().count(key) == 1) << key << " missing in row " << i;
    }
    EXPECT_EQ(Number(row, "robots"), static_cast<double>(i + 1));
    EXPECT_EQ(Number(row, "fps"), 5.0);
    EXPECT_GT(Number(row, "achieved_fps"), 0.0);
    EXPECT_GT(Number(row, "frames"), 0.0);
    EXPECT_EQ(Number(row, "frames"), Number(row, "frames_sent"));
    EXPECT_LE(Number(row, "p50_ms"), Number(row, "p95_ms"));
    EXPECT_LE(Number(row, "p95_ms"), Number(row, "p99_ms"));
    EXPECT_LE(Number(row, "p99_ms"), Number(row, "max_ms"));
    // The loadgen spawned the server, so it knows its pid: usage is measured.
    EXPECT_GT(Number(row, "server_peak_rss_mib"), 0.0);
    ASSERT_TRUE(row.fields().at("errors").has_struct_value());
    EXPECT_EQ(row.fields().at("errors").struct_value().fields_size(), 0);
  }
  // The human table went to stderr, not into the JSON.
  EXPECT_NE(run.err.find("| robots |"), std::string::npos) << run.err;
}

TEST_F(LoadgenPacedTest, FindCapacityIsBoundedAndAgreesWithItsProbes) {
  // One attempt per count, so each count is probed once (capacity_search_test
  // covers the repeats of a failed count).
  CliResult run = Run({"--find-capacity", "--max-robots", "2", "--seconds", "2", "--fps", "5",
                       "--probe-attempts", "1"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  std::vector<Struct> objects = JsonLines(run.out);
  ASSERT_GE(objects.size(), 2u) << run.out;  // at least one probe, then the result
  const Struct& result = objects.back();
  ASSERT_TRUE(result.fields().count("capacity_robots") == 1) << run.out;
  const int capacity = static_cast<int>(Number(result, "capacity_robots"));
  EXPECT_GE(capacity, 0);
  EXPECT_LE(capacity, 2);
  EXPECT_EQ(Number(result, "probes"), static_cast<double>(objects.size() - 1));

  // The probes: 1, then 2 only if 1 held; each once, each with its verdict.
  std::map<int, bool> sustained;
  for (size_t i = 0; i + 1 < objects.size(); ++i) {
    const Struct& probe = objects[i];
    const int robots = static_cast<int>(Number(probe, "robots"));
    ASSERT_TRUE(probe.fields().count("sustained") == 1) << i;
    EXPECT_TRUE(sustained.emplace(robots, probe.fields().at("sustained").bool_value()).second)
        << robots << " probed twice";
    EXPECT_EQ(Number(probe, "fps"), 5.0);
    // An unsustained probe says why; a sustained one had no error.
    if (sustained[robots]) {
      EXPECT_EQ(probe.fields().at("errors").struct_value().fields_size(), 0);
      EXPECT_EQ(probe.fields().at("reason").string_value(), "");
    } else {
      EXPECT_NE(probe.fields().at("reason").string_value(), "");
    }
  }
  ASSERT_TRUE(sustained.count(1)) << "the search starts at one robot";
  EXPECT_EQ(sustained.count(2), sustained[1] ? 1u : 0u);
  // The capacity is the largest sustained count, and the next one up (when
  // under the cap) was probed and did not hold.
  if (capacity > 0) {
    EXPECT_TRUE(sustained.at(capacity));
  }
  if (capacity < 2) {
    EXPECT_FALSE(sustained.at(capacity + 1));
  }
}

TEST_F(LoadgenPacedTest, FindCapacityFlagsAreCheckedBeforeAnyRun) {
  CliResult both = Run({"--find-capacity", "--robots", "4"});
  EXPECT_EQ(both.exit_code, 2);
  EXPECT_NE(both.err.find("--robots"), std::string::npos) << both.err;
  CliResult cap = Run({"--find-capacity", "--max-robots", "0"});
  EXPECT_EQ(cap.exit_code, 2);
  EXPECT_NE(cap.err.find("--max-robots"), std::string::npos) << cap.err;
  CliResult without = Run({"--max-p99-ms", "50"});
  EXPECT_EQ(without.exit_code, 2);
  EXPECT_NE(without.err.find("--find-capacity"), std::string::npos) << without.err;
}

}  // namespace
}  // namespace topos::testing
