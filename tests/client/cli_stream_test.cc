// topos-client stream against a real server: every source type, the
// readable log, --json parsed back, the progress bar on a terminal, a
// server killed mid-stream, --ground-truth and --descriptors.
#include <signal.h>
#include <unistd.h>

#include <set>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "gmock/gmock.h"
#include "google/protobuf/struct.pb.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/videoio.hpp"
#include "tests/client/cli_fixture.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr int kFrames = 48;

// The summary line's numbers.
google::protobuf::Struct Summary(const std::string& out) {
  google::protobuf::Struct summary;
  const std::string line = SummaryLine(out);
  EXPECT_FALSE(line.empty()) << out;
  EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(line, &summary).ok()) << line;
  return summary.fields().at("summary").struct_value();
}

double Field(const google::protobuf::Struct& s, const std::string& name) {
  auto it = s.fields().find(name);
  return it == s.fields().end() ? -1 : it->second.number_value();
}

// Writes the folder's frames as an MJPG AVI.
std::string WriteVideo(const std::filesystem::path& folder, const std::filesystem::path& out) {
  cv::VideoWriter writer(out.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                         cv::Size(320, 240));
  EXPECT_TRUE(writer.isOpened());
  for (const auto& file : ListImages(folder)) writer.write(cv::imread(file.string()));
  writer.release();
  return out.string();
}

TEST_F(CliTest, FolderStreamLogsPlaceEventsAndASummary) {
  const auto folder = SyntheticFolder("cloudy", kFrames);
  CliResult r = RunCli(With({"stream", "--map", "walk", "--robot", "r1", "--images", folder}));
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("session maps/walk/sessions/"));
  EXPECT_THAT(r.out, HasSubstr("place detected: frames "));
  EXPECT_THAT(r.out, HasSubstr("learned as place 1"));
  EXPECT_THAT(r.out,
              HasSubstr(absl::StrCat("summary: ", kFrames, " frames sent, acknowledged up to ",
                                     kFrames, ", 0 refused, 0 dropped")));
  EXPECT_THAT(r.out, Not(HasSubstr("frame 1 ")));  // frame lines only with -v

  CliResult verbose =
      RunCli(With({"-v", "stream", "--map", "walk", "--robot", "r2", "--images", folder}));
  ASSERT_EQ(verbose.exit_code, 0) << verbose.err;
  EXPECT_THAT(verbose.out, HasSubstr("frame 1 "));
  EXPECT_THAT(verbose.out, HasSubstr(absl::StrCat("frame ", kFrames, " ")));
}

TEST_F(CliTest, JsonOutputIsOneEventPerLineAndParsesBack) {
  const auto folder = SyntheticFolder("cloudy", kFrames);
  CliResult r =
      RunCli(With({"--json", "stream", "--map", "walk", "--robot", "r1", "--images", folder}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<v1::NavigateEvent> events = ParseEvents(r.out);
  ASSERT_FALSE(events.empty());
  EXPECT_TRUE(events.front().has_session_opened());
  int results = 0, detected = 0, decisions = 0;
  uint64_t last_ack = 0;
  for (const auto& e : events) {
    EXPECT_EQ(e.map(), "maps/walk");
    results += e.has_frame_result();
    detected += e.has_place_detected();
    decisions += e.has_place_learned() || e.has_place_recognized();
    if (e.has_acknowledgement()) last_ack = e.acknowledgement().sequence_number();
  }
  EXPECT_EQ(results, kFrames);
  EXPECT_GE(detected, 1);
  EXPECT_EQ(decisions, detected);
  EXPECT_EQ(last_ack, static_cast<uint64_t>(kFrames));
  const auto summary = Summary(r.out);
  EXPECT_EQ(Field(summary, "framesSent"), kFrames);
  EXPECT_EQ(Field(summary, "framesAcknowledged"), kFrames);
  EXPECT_EQ(Field(summary, "placesDetected"), detected);
}

TEST_F(CliTest, VideoFileAndNetworkStreamAreSources) {
  const auto video = WriteVideo(SyntheticFolder("cloudy", kFrames), scratch_.path() / "walk.avi");
  CliResult file = RunCli(With({"--json", "stream", "--map", "video", "--robot", "file", "--video",
                                video, "--jpeg-quality", "80"}));
  ASSERT_EQ(file.exit_code, 0) << file.err;
  EXPECT_EQ(Field(Summary(file.out), "framesAcknowledged"), kFrames);

  // The same file over HTTP, as a network camera would serve it.
  const int port = FreePort();
  auto http =
      RunningProgram::Start({"/usr/bin/python3", "-m", "http.server", std::to_string(port),
                             "--bind", "127.0.0.1", "--directory", scratch_.path().string()});
  ASSERT_NE(http, nullptr);
  CliResult net;
  for (int attempt = 0; attempt < 50; ++attempt) {  // until the HTTP server listens
    net =
        RunCli(With({"--json", "stream", "--map", "video", "--robot", "net", "--video",
                     absl::StrCat("http://127.0.0.1:", port, "/walk.avi"), "--max-frames", "20"}));
    if (net.exit_code != 6) break;
    usleep(100000);
  }
  http->Signal(SIGTERM);
  ASSERT_EQ(net.exit_code, 0) << net.err;
  EXPECT_EQ(Field(Summary(net.out), "framesAcknowledged"), 20);
}

TEST_F(CliTest, ResizedFramesAreReencoded) {
  const auto folder = SyntheticFolder("cloudy", kFrames);
  CliResult r = RunCli(With({"--json", "stream", "--map", "small", "--robot", "r1", "--images",
                             folder, "--resize", "160", "--max-frames", "10"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Field(Summary(r.out), "framesAcknowledged"), 10);
  EXPECT_EQ(Field(Summary(r.out), "framesRefused"), 0);
}

TEST_F(CliTest, AMissingCameraIsAnUnreadableSource) {
  CliResult r =
      RunCli(With({"stream", "--map", "cam", "--robot", "r1", "--camera", "/dev/video97"}));
  EXPECT_EQ(r.exit_code, 6) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("cannot open camera /dev/video97"));
}

TEST_F(CliTest, ProgressBarOnATerminal) {
  if (access("/usr/bin/script", X_OK) != 0) GTEST_SKIP() << "script(1) is not installed";
  const auto folder = SyntheticFolder("cloudy", kFrames);
  // script(1) gives the client a terminal; its output is the terminal's.
  const std::string command =
      absl::StrCat(ShellQuote(ClientBinaryPath()), " --server ", server_->target(),
                   " stream --map bar --robot r1 --images ", ShellQuote(folder.string()));
  CliResult r = RunProgram({"/usr/bin/script", "-qec", command, "/dev/null"});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr(absl::StrCat("/", kFrames, " frames")));
  EXPECT_THAT(r.out, HasSubstr("frames/s"));
  EXPECT_THAT(r.out, HasSubstr("ETA"));
  // Not on a pipe.
  CliResult piped = RunCli(With({"stream", "--map", "bar", "--robot", "r2", "--images", folder}));
  EXPECT_THAT(piped.err, Not(HasSubstr("ETA")));
}

// What a stream decided, frame by frame and place by place, without the
// map's name: equal for two streams that computed the same descriptors.
std::vector<std::string> Decisions(const std::vector<v1::NavigateEvent>& events) {
  std::vector<std::string> out;
  for (const auto& e : events) {
    if (e.has_frame_result()) {
      out.push_back(absl::StrFormat(
          "frame %d %d %.6g %.6g", e.frame_result().sequence_number(), e.frame_result().status(),
          e.frame_result().intensity_distance(), e.frame_result().hue_distance()));
    } else if (e.has_place_detected()) {
      out.push_back(absl::StrFormat(
          "detected %d-%d %d subplaces", e.place_detected().first_sequence_number(),
          e.place_detected().last_sequence_number(), e.place_detected().subplaces_size()));
    } else if (e.has_place_learned() || e.has_place_recognized()) {
      const bool learned = e.has_place_learned();
      const std::string& place = learned ? e.place_learned().place() : e.place_recognized().place();
      out.push_back(absl::StrFormat(
          "%s %s/%d %.6g", learned ? "learned" : "recognised", place.substr(place.rfind('/') + 1),
          learned ? e.place_learned().subplace_index() : e.place_recognized().subplace_index(),
          learned ? e.place_learned().score() : e.place_recognized().score()));
    }
  }
  return out;
}

// A robot that computes the descriptors itself gets the very decisions the
// server makes from the images (same walk, same map config: same frame
// distances, places, recognitions of a second walk), and sends a fraction
// of the bytes.
TEST_F(CliTest, DescriptorsComputedOnTheRobotGiveTheServersDecisions) {
  const auto folder = SyntheticFolder("cloudy", kFrames);
  std::vector<std::string> decisions[2];
  double bytes_per_frame[2];
  for (int mode = 0; mode < 2; ++mode) {
    const std::string map = mode == 0 ? "pixels" : "descriptors";
    for (const std::string robot : {"r1", "r2"}) {
      std::vector<std::string> args = {"--json",  "stream", "--map",    map,
                                       "--robot", robot,    "--images", folder.string()};
      if (mode == 1) args.push_back("--descriptors");
      CliResult r = RunCli(With(args));
      ASSERT_EQ(r.exit_code, 0) << r.err;
      const auto summary = Summary(r.out);
      EXPECT_EQ(Field(summary, "framesAcknowledged"), kFrames);
      EXPECT_EQ(Field(summary, "framesRefused"), 0);
      for (const std::string& d : Decisions(ParseEvents(r.out))) {
        decisions[mode].push_back(robot + " " + d);
      }
      bytes_per_frame[mode] = Field(summary, "bytesSent") / kFrames;
    }
  }
  EXPECT_THAT(decisions[0], ::testing::Contains(::testing::HasSubstr("r2 recognised")));
  EXPECT_EQ(decisions[0], decisions[1]);
  // A descriptor is its float values (default config: 1356 of them) and a
  // few bytes of framing; the synthetic PNGs are far larger.
  EXPECT_GE(bytes_per_frame[1], 1356 * 4);
  EXPECT_LT(bytes_per_frame[1], 1356 * 4 + 64);
  EXPECT_LT(bytes_per_frame[1] * 4, bytes_per_frame[0]);
}

// The server dies (SIGKILL) mid-stream; another server on the same data
// directory comes up at the second address. The client fails over, resumes
// the session, and every frame counts once in the map.
TEST_F(CliTest, ServerKilledMidStreamNoFrameLostOrCountedTwice) {
  const auto folder = SyntheticFolder("cloudy", kFrames);
  const int second_port = FreePort();
  const std::string second = absl::StrCat("127.0.0.1:", second_port);
  auto client = RunningProgram::Start({ClientBinaryPath(), "--json", "--server",
                                       absl::StrCat(server_->target(), ",", second), "stream",
                                       "--map", "crash", "--robot", "r1", "--images",
                                       folder.string(), "--window", "8", "--rate", "40"});
  std::string before;
  for (auto line = client->ReadLine(); line.has_value(); line = client->ReadLine()) {
    before += *line + "\n";
    if (absl::StrContains(*line, "\"acknowledgement\":{\"sequenceNumber\":\"12\"")) break;
  }
  server_->KillAndWait(SIGKILL);
  auto restarted = ServerProcess::Start(ServerBinaryPath(), (scratch_.path() / "db").string(),
                                        {"--worker-threads", "2", "--listen", second});
  ASSERT_TRUE(restarted.ok()) << restarted.status();
  std::string after;
  ASSERT_EQ(client->Wait(&after), 0) << client->Stderr();
  const std::string out = before + after;
  const auto events = ParseEvents(out);
  std::set<uint64_t> results;
  int resumed = 0;
  for (const auto& e : events) {
    if (e.has_frame_result()) {
      EXPECT_NE(e.frame_result().status(), v1::FRAME_STATUS_DUPLICATE);
      results.insert(e.frame_result().sequence_number());
    }
    if (e.has_session_opened() && e.session_opened().resumed()) ++resumed;
  }
  EXPECT_EQ(resumed, 1);
  EXPECT_EQ(results.size(), static_cast<size_t>(kFrames));  // none missing
  const auto summary = Summary(out);
  EXPECT_EQ(Field(summary, "reconnects"), 1);
  EXPECT_EQ(Field(summary, "framesAcknowledged"), kFrames);
  // The map counted each frame once.
  CliResult map = RunCli({"--json", "--server", second, "maps", "show", "crash"});
  ASSERT_EQ(map.exit_code, 0) << map.err;
  EXPECT_THAT(map.out, HasSubstr(absl::StrCat("\"frameCount\":\"", kFrames, "\"")));
}

// The scoring itself is bench/lib's (tested there); here: the client
// attributes the map's earlier places to the referenced folder and prints
// the harness's counts. The revisit is the same walk again (a copy of the
// folder), so its places have counterparts.
TEST_F(CliTest, GroundTruthScoresTheRevisit) {
  const auto first = SyntheticFolder("cloudy", kFrames);
  const auto again = scratch_.path() / "again";
  std::filesystem::copy(first, again);
  ASSERT_EQ(
      RunCli(With({"-q", "stream", "--map", "gt", "--robot", "day", "--images", first})).exit_code,
      0);
  CliResult r = RunCli(
      With({"--json", "stream", "--map", "gt", "--robot", "again", "--images", again,
            "--ground-truth", "index", "--reference", absl::StrCat("day=", first.string())}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto gt = Summary(r.out).fields().at("groundTruth").struct_value();
  int detected = 0;
  for (const auto& e : ParseEvents(r.out)) detected += e.has_place_detected();
  EXPECT_EQ(Field(gt, "places"), detected);
  EXPECT_GE(Field(gt, "withCounterpart"), 1);
  EXPECT_LE(Field(gt, "trueRecognitions"), Field(gt, "recognitions"));
  EXPECT_TRUE(gt.fields().count("detection"));  // labels.csv is there

  CliResult readable =
      RunCli(With({"stream", "--map", "gt", "--robot", "third", "--images", again, "--ground-truth",
                   "index", "--reference", absl::StrCat("day=", first.string())}));
  ASSERT_EQ(readable.exit_code, 0) << readable.err;
  EXPECT_THAT(readable.out, HasSubstr("ground truth (frame i = frame i, tolerance 2):"));
  EXPECT_THAT(readable.out, HasSubstr("precision"));
  EXPECT_THAT(readable.out, HasSubstr("place detection (labels.csv):"));
  // Robot "again" is not referenced: its frames count as unknown.
  EXPECT_THAT(readable.out, HasSubstr("robots without --reference"));

  // Under "index" a place recognised by several referenced robots (frame i
  // is the same spot whoever sent it) is attributed, not refused.
  CliResult places = RunCli(With({"--json", "places", "list", "gt"}));
  ASSERT_EQ(places.exit_code, 0) << places.err;
  int shared = 0;
  for (absl::string_view line : absl::StrSplit(places.out, '\n', absl::SkipEmpty())) {
    google::protobuf::Struct place;
    ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(std::string(line), &place).ok())
        << line;
    shared += place.fields().at("contributingRobots").list_value().values_size() > 1;
  }
  ASSERT_GE(shared, 1) << places.out;  // the walk again was recognised
  CliResult all =
      RunCli(With({"stream", "--map", "gt", "--robot", "fourth", "--images", again,
                   "--ground-truth", "index", "--reference", absl::StrCat("day=", first.string()),
                   "--reference", absl::StrCat("again=", again.string()), "--reference",
                   absl::StrCat("third=", again.string())}));
  ASSERT_EQ(all.exit_code, 0) << all.err;
  EXPECT_THAT(all.out, HasSubstr("ground truth (frame i = frame i, tolerance 2):"));
  EXPECT_THAT(all.out, Not(HasSubstr("robots without --reference")));
}

}  // namespace
}  // namespace topos::testing
