// topos-client's map commands against a real server: maps, places, watch,
// recognize, export/import and health, readable and --json.
#include <signal.h>

#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "tests/client/cli_fixture.h"
#include "topos/v1/topos_service.pb.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

template <typename Message>
Message ParseLine(const std::string& line) {
  Message message;
  EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(line, &message).ok()) << line;
  return message;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

TEST_F(CliTest, MapsCreateListShowDelete) {
  CliResult created = RunCli(With({"maps", "create", "lab", "--display-name", "The lab", "--config",
                                   R"({"memory": {"recognitionThreshold": 1.5}})"}));
  ASSERT_EQ(created.exit_code, 0) << created.err;
  EXPECT_THAT(created.out, HasSubstr("created maps/lab (descriptor fingerprint "));

  CliResult list = RunCli(With({"maps", "list"}));
  ASSERT_EQ(list.exit_code, 0) << list.err;
  EXPECT_THAT(list.out, HasSubstr("maps/lab"));
  EXPECT_THAT(list.out, HasSubstr("The lab"));
  CliResult json = RunCli(With({"--json", "maps", "list"}));
  ASSERT_EQ(json.exit_code, 0);
  ASSERT_EQ(Lines(json.out).size(), 1u) << json.out;
  EXPECT_EQ(ParseLine<v1::Map>(Lines(json.out)[0]).name(), "maps/lab");

  CliResult show = RunCli(With({"--json", "maps", "show", "maps/lab"}));
  ASSERT_EQ(show.exit_code, 0) << show.err;
  const v1::Map map = ParseLine<v1::Map>(Lines(show.out)[0]);
  EXPECT_EQ(map.display_name(), "The lab");
  EXPECT_DOUBLE_EQ(map.config().memory().recognition_threshold(), 1.5);
  CliResult readable = RunCli(With({"maps", "show", "lab"}));
  EXPECT_THAT(readable.out, HasSubstr("recognitionThreshold"));

  CliResult deleted = RunCli(With({"maps", "delete", "lab"}));
  ASSERT_EQ(deleted.exit_code, 0) << deleted.err;
  EXPECT_THAT(RunCli(With({"maps", "list"})).out, Not(HasSubstr("maps/lab")));
}

TEST_F(CliTest, PlacesListAndShowAfterAStream) {
  const auto folder = SyntheticFolder("cloudy", 48);
  ASSERT_EQ(RunCli(With({"-q", "stream", "--map", "p", "--robot", "walker", "--images", folder}))
                .exit_code,
            0);
  CliResult list = RunCli(With({"places", "list", "p"}));
  ASSERT_EQ(list.exit_code, 0) << list.err;
  EXPECT_THAT(list.out, HasSubstr("place 1"));
  EXPECT_THAT(list.out, HasSubstr("robots walker"));
  CliResult json = RunCli(With({"--json", "places", "list", "p"}));
  const auto lines = Lines(json.out);
  ASSERT_GE(lines.size(), 1u);
  const v1::Place first = ParseLine<v1::Place>(lines[0]);
  EXPECT_EQ(first.name(), "maps/p/places/1");
  EXPECT_TRUE(first.members().empty());  // basic view

  CliResult show = RunCli(With({"--json", "places", "show", "p", "1"}));
  ASSERT_EQ(show.exit_code, 0) << show.err;
  const v1::Place full = ParseLine<v1::Place>(Lines(show.out)[0]);
  EXPECT_EQ(full.members_size(), full.member_count());
  EXPECT_FALSE(full.thumbnail_jpeg().empty());  // the server's, from the PNG frames
  const std::string text = RunCli(With({"places", "show", "p", "maps/p/places/1"})).out;
  EXPECT_THAT(text, HasSubstr("members (sequence numbers): "));
  EXPECT_THAT(text, HasSubstr(absl::StrCat("thumbnail: ", full.thumbnail_jpeg().size(), " bytes")));
}

TEST_F(CliTest, WatchSeesAnotherRobotsPlaceEvents) {
  ASSERT_EQ(RunCli(With({"maps", "create", "w"})).exit_code, 0);
  auto watch = RunningProgram::Start({ClientBinaryPath(), "--json", "--server", server_->target(),
                                      "watch", "w", "--count", "2", "--duration", "120"});
  // The watch is registered once it prints nothing and streams start; give
  // it the time to connect by streaming twice if needed.
  CliResult streamed;
  for (int i = 0; i < 2; ++i) {
    streamed = RunCli(With({"-q", "stream", "--map", "w", "--robot", absl::StrCat("r", i),
                            "--images", SyntheticFolder("cloudy", 48)}));
    ASSERT_EQ(streamed.exit_code, 0) << streamed.err;
  }
  std::string out;
  ASSERT_EQ(watch->Wait(&out), 0) << watch->Stderr();
  const auto events = ParseEvents(out);
  ASSERT_GE(events.size(), 2u) << out;
  for (const auto& e : events) {
    EXPECT_TRUE(e.has_place_detected() || e.has_place_learned() || e.has_place_recognized());
    EXPECT_THAT(e.robot_id(), ::testing::StartsWith("r"));
  }
}

TEST_F(CliTest, RecognizeLocalisesFramesWithoutChangingTheMap) {
  const auto folder = SyntheticFolder("cloudy", 48);
  ASSERT_EQ(
      RunCli(With({"-q", "stream", "--map", "rec", "--robot", "r", "--images", folder})).exit_code,
      0);
  const auto images = ListImages(folder);
  std::vector<std::string> args = {"--json", "recognize", "rec"};
  for (int i = 0; i < 12; ++i) args.push_back(images[i].string());
  CliResult r = RunCli(With(args));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto response = ParseLine<v1::RecognizeResponse>(Lines(r.out)[0]);
  EXPECT_GE(response.query_subplaces_size(), 1);
  // The same query as descriptors computed here gets the same answer.
  std::vector<std::string> descriptor_args = args;
  descriptor_args.push_back("--descriptors");
  CliResult d = RunCli(With(descriptor_args));
  ASSERT_EQ(d.exit_code, 0) << d.err;
  EXPECT_EQ(ParseLine<v1::RecognizeResponse>(Lines(d.out)[0]).DebugString(),
            response.DebugString());
  args.erase(args.begin());
  EXPECT_THAT(RunCli(With(args)).out, HasSubstr("the 12 frames made"));
  // Recognize learns nothing.
  CliResult before = RunCli(With({"--json", "places", "list", "rec"}));
  r = RunCli(With(args));
  EXPECT_EQ(RunCli(With({"--json", "places", "list", "rec"})).out, before.out);
}

TEST_F(CliTest, ExportThenImportGivesTheSameMap) {
  const auto folder = SyntheticFolder("cloudy", 48);
  ASSERT_EQ(
      RunCli(With({"-q", "stream", "--map", "src", "--robot", "r", "--images", folder})).exit_code,
      0);
  const std::string file = (scratch_.path() / "src.topos").string();
  CliResult exported = RunCli(With({"export", "src", file}));
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  EXPECT_THAT(exported.out, HasSubstr("exported maps/src"));
  EXPECT_FALSE(std::filesystem::exists(file + ".partial"));
  CliResult imported = RunCli(With({"--json", "import", file, "copy"}));
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  const v1::Map copy = ParseLine<v1::Map>(Lines(imported.out)[0]);
  EXPECT_EQ(copy.name(), "maps/copy");
  const v1::Map src =
      ParseLine<v1::Map>(Lines(RunCli(With({"--json", "maps", "show", "src"})).out)[0]);
  EXPECT_EQ(copy.place_count(), src.place_count());
  EXPECT_EQ(Lines(RunCli(With({"places", "list", "copy"})).out).size(),
            Lines(RunCli(With({"places", "list", "src"})).out).size());
}

TEST_F(CliTest, HealthWithJustAnAddress) {
  CliResult ok = RunCli({"--server", server_->target(), "health"});
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_EQ(ok.out, "SERVING\n");
  // The address from the environment, as a container health check has it.
  CliResult env = RunProgram(
      {"/usr/bin/env", "TOPOS_SERVER=" + server_->target(), ClientBinaryPath(), "health"});
  EXPECT_EQ(env.exit_code, 0) << env.err;
  server_->KillAndWait(SIGKILL);
  CliResult gone = RunCli({"--server", server_->target(), "--connect-timeout", "1", "health"});
  EXPECT_EQ(gone.exit_code, 3) << gone.out << gone.err;
}

TEST_F(CliTest, EveryCommandHasHelp) {
  for (std::vector<std::string> command : {std::vector<std::string>{},
                                           {"stream"},
                                           {"maps"},
                                           {"maps", "list"},
                                           {"maps", "create"},
                                           {"maps", "show"},
                                           {"maps", "delete"},
                                           {"maps", "set-state"},
                                           {"places"},
                                           {"places", "list"},
                                           {"places", "show"},
                                           {"watch"},
                                           {"recognize"},
                                           {"export"},
                                           {"import"},
                                           {"move-map"},
                                           {"health"},
                                           {"view"}}) {
    command.push_back("--help");
    CliResult r = RunCli(command);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_THAT(r.out, HasSubstr("Usage:")) << command[0];
  }
  EXPECT_THAT(RunCli({"--help"}).out, HasSubstr("Exit codes:"));
}

}  // namespace
}  // namespace topos::testing
