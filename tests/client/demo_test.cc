// `make demo` on a fresh clone: scripts/demo.sh with no ../shared/data
// (TOPOS_DATA_DIR pointed at an empty folder), a real topos-server over
// loopback and topos-client's --json summaries read back. The demo must
// show the method working: several places learned on the first walk, the
// revisit recognising them where the ground truth says they are, and no
// false recognition on any traversal (night included).
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "gmock/gmock.h"
#include "google/protobuf/struct.pb.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "tests/client/cli_runner.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;

double Number(const google::protobuf::Struct& s, const std::string& name) {
  auto it = s.fields().find(name);
  return it == s.fields().end() ? -1 : it->second.number_value();
}

// The {"summary": ...} objects of the output, in order.
std::vector<google::protobuf::Struct> Summaries(const std::string& out) {
  std::vector<google::protobuf::Struct> summaries;
  for (absl::string_view line : absl::StrSplit(out, '\n', absl::SkipEmpty())) {
    if (!absl::StartsWith(line, "{\"summary\":")) continue;
    google::protobuf::Struct parsed;
    EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(std::string(line), &parsed).ok())
        << line;
    summaries.push_back(parsed.fields().at("summary").struct_value());
  }
  return summaries;
}

TEST(DemoTest, WithoutTheDataLearnsPlacesAndRecognisesThemOnTheRevisit) {
  ScratchDir scratch;
  const std::filesystem::path no_data = scratch.path() / "no-data";
  std::filesystem::create_directories(no_data);
  const CliResult r = RunProgram(
      {"/usr/bin/env", absl::StrCat("TOPOS_DATA_DIR=", no_data.string()),
       absl::StrCat("TOPOS_DEMO_DATA_DIR=", (scratch.path() / "var").string()),
       absl::StrCat("TOPOS_DEMO_OUT_DIR=", (scratch.path() / "out").string()), "TOPOS_DEMO_JSON=1",
       "bash", TOPOS_SOURCE_DIR "/scripts/demo.sh", TOPOS_BINARY_DIR});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("../shared/data is absent; rendering a synthetic site"));

  const std::vector<google::protobuf::Struct> s = Summaries(r.out);
  ASSERT_EQ(s.size(), 3u) << r.out;  // cloudy, cloudy again, night
  for (const auto& summary : s) {
    EXPECT_EQ(Number(summary, "framesSent"), 200);
    EXPECT_EQ(Number(summary, "framesAcknowledged"), 200);
    EXPECT_EQ(Number(summary, "framesRefused"), 0);
  }
  // Traversal 1: the walk is cut into several places, all learned (the map
  // is empty).
  EXPECT_GE(Number(s[0], "placesLearned"), 2) << r.out;
  EXPECT_EQ(Number(s[0], "placesRecognized"), 0);
  EXPECT_EQ(s[0].fields().count("groundTruth"), 0u);

  // Traversal 2, the same route again: recognitions the ground truth scores
  // true, none false.
  ASSERT_EQ(s[1].fields().count("groundTruth"), 1u) << r.out;
  const auto& revisit = s[1].fields().at("groundTruth").struct_value();
  EXPECT_GE(Number(revisit, "trueRecognitions"), 1) << r.out;
  EXPECT_EQ(Number(revisit, "falseRecognitions"), 0) << r.out;
  EXPECT_GE(Number(s[1], "placesRecognized"), 1);

  // Traversal 3, at night: reported as it is — whatever it recognises must
  // be right; its places are detected (not lost as dark frames).
  ASSERT_EQ(s[2].fields().count("groundTruth"), 1u) << r.out;
  const auto& night = s[2].fields().at("groundTruth").struct_value();
  EXPECT_EQ(Number(night, "falseRecognitions"), 0) << r.out;
  EXPECT_GE(Number(s[2], "placesDetected"), 2) << r.out;

  EXPECT_TRUE(std::filesystem::exists(scratch.path() / "out" / "demo-map.html"));
}

}  // namespace
}  // namespace topos::testing
