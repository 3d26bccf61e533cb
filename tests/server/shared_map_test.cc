// Two robots share one map over real loopback gRPC and a real RocksDB, and a
// third party watches it: robot "day" streams GardensPoint day_right, robot
// "night" streams night_right at the same time, as JPEG bytes through the
// client library, with the pre-issue-9 map settings (below). The night robot
// stays 60 frames behind the day robot's acknowledgements (both streams are
// open and interleaved throughout), so the day places it can recognise exist
// by the time its own places close.
//
// Checked: every recognition by the night robot refers to a place the day
// robot learned at the same spot (at least half of the night place's frames
// within 2 frames of the day frames it was learned from: the evaluation's
// counting rule); at least one such recognition happens; the watcher sees
// every learn and recognise event of both robots, tagged with the right robot.
#include <atomic>
#include <chrono>
#include <fstream>
#include <iterator>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "client/navigation_client.h"
#include "core/image_header.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

constexpr uint64_t kNightLag = 60;

std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Night frame i shows the place of day frame i (both streams number frame i
// as i + 1); a day frame within this many frames counts as its counterpart
// (EVALUATION.md's GardensPoint tolerance).
constexpr uint64_t kTolerance = 2;

// The frames behind one robot's decisions: each learn or recognition decides
// one subplace of the PlaceDetected before it.
struct DecidedFrames {
  std::map<std::string, std::set<uint64_t>> learned;  // place -> its frames
  std::vector<std::pair<std::string, std::vector<uint64_t>>> recognized;
};

DecidedFrames FramesOfDecisions(const std::vector<NavigateEvent>& events) {
  DecidedFrames out;
  std::map<int, std::vector<uint64_t>> subplaces;  // of the last PlaceDetected
  for (const NavigateEvent& e : events) {
    if (e.has_place_detected()) {
      subplaces.clear();
      for (const auto& subplace : e.place_detected().subplaces()) {
        subplaces[subplace.index()].assign(subplace.sequence_numbers().begin(),
                                           subplace.sequence_numbers().end());
      }
    } else if (e.has_place_learned()) {
      const auto& frames = subplaces[e.place_learned().subplace_index()];
      out.learned[e.place_learned().place()].insert(frames.begin(), frames.end());
    } else if (e.has_place_recognized()) {
      out.recognized.emplace_back(e.place_recognized().place(),
                                  subplaces[e.place_recognized().subplace_index()]);
    }
  }
  return out;
}

// The evaluation's counting rule (bench/lib/place_replay.h): a recognition
// is right iff at least half of its night frames have a counterpart among
// the day frames of the recognised place.
bool RightRecognition(const std::vector<uint64_t>& night, const std::set<uint64_t>& day) {
  size_t with_counterpart = 0;
  for (uint64_t frame : night) {
    const auto it = day.lower_bound(frame > kTolerance ? frame - kTolerance : 0);
    with_counterpart += it != day.end() && *it <= frame + kTolerance;
  }
  return !night.empty() && 2 * with_counterpart >= night.size();
}

// Events of one robot's session, collected from the client's callback thread.
struct RobotEvents {
  std::mutex mutex;
  std::vector<NavigateEvent> events;
  void Add(const NavigateEvent& e) {
    std::lock_guard<std::mutex> lock(mutex);
    events.push_back(e);
  }
};

TEST(SharedMapTest, NightRobotRecognisesWhatTheDayRobotLearnedWhileAWatcherSeesBoth) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const auto day_files = ListImages(gp / "day_right");
  const auto night_files = ListImages(gp / "night_right");
  ASSERT_EQ(day_files.size(), 200u);
  ASSERT_EQ(night_files.size(), 200u);

  ScratchDir dir;
  server::ServerOptions options = LoopbackOptions((dir.path() / "db").string());
  auto server = server::ToposServer::Start(options);
  ASSERT_TRUE(server.ok()) << server.status();
  const std::string target = "127.0.0.1:" + std::to_string((*server)->port());

  auto client = client::NavigationClient::Create(target);
  ASSERT_TRUE(client.ok()) << client.status();
  // The pre-issue-9 map settings (coherency places, tree walk, τ_r 0.85):
  // under them night_right recognises day_right places (EVALUATION.md); the
  // precision-first defaults recognise none at night on this pair, and this
  // test is about two robots sharing one map, not about the defaults.
  v1::MapConfig config;
  config.mutable_detector()->set_segmentation(v1::SEGMENTATION_COHERENCY);
  config.mutable_memory()->set_recognition_rule(v1::RECOGNITION_RULE_TREE_WALK);
  config.mutable_memory()->set_recognition_threshold(0.85);
  config.mutable_memory()->set_max_column_shift(0);
  config.mutable_memory()->set_view_column_length(0);
  auto map = (*client)->GetOrCreateMap("campus", config);
  ASSERT_TRUE(map.ok()) << map.status();

  RobotEvents day_events, night_events;
  auto day = (*client)->OpenSession("campus", "day", [&](const NavigateEvent& e) {
    day_events.Add(e);
  });
  ASSERT_TRUE(day.ok()) << day.status();
  auto night = (*client)->OpenSession("campus", "night", [&](const NavigateEvent& e) {
    night_events.Add(e);
  });
  ASSERT_TRUE(night.ok()) << night.status();

  // The watcher: a plain WatchMap call, read on its own thread (started
  // after the sessions opened, so no ASSERT below can leave it running).
  auto stub = Connect((*server)->port());
  grpc::ClientContext watch_context;
  watch_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
  v1::WatchMapRequest watch_request;
  watch_request.set_map(map->name());
  auto watch = stub->WatchMap(&watch_context, watch_request);
  watch->WaitForInitialMetadata();  // registered: nothing after this is missed
  std::vector<NavigateEvent> watched;
  std::atomic<int> watched_decisions{0};
  std::thread watcher([&] {
    NavigateEvent e;
    while (watch->Read(&e)) {
      watched.push_back(e);
      if (e.has_place_learned() || e.has_place_recognized()) ++watched_decisions;
    }
  });

  auto frame_of = [](const std::filesystem::path& path, uint64_t sequence) {
    v1::Frame frame;
    frame.set_sequence_number(sequence);
    std::string bytes = ReadBytes(path);
    const absl::StatusOr<ImageHeader> header = ReadImageHeader(bytes);
    if (header.ok()) {  // a bad file is left to the server to refuse
      frame.mutable_encoded_image()->set_width(header->width);
      frame.mutable_encoded_image()->set_height(header->height);
    }
    frame.mutable_encoded_image()->set_data(std::move(bytes));
    return frame;
  };
  std::atomic<bool> failed{false};
  std::thread day_robot([&] {
    for (size_t i = 0; i < day_files.size() && !failed; ++i) {
      if (absl::Status s = (*day)->Send(frame_of(day_files[i], i + 1)); !s.ok()) {
        std::fprintf(stderr, "day robot: Send %zu: %s\n", i + 1, s.ToString().c_str());
        failed = true;
      }
    }
    if (absl::Status s = (*day)->Finish(); !s.ok()) {
      std::fprintf(stderr, "day robot: Finish: %s\n", s.ToString().c_str());
      failed = true;
    }
  });
  std::thread night_robot([&] {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    for (size_t i = 0; i < night_files.size() && !failed; ++i) {
      const uint64_t lead = std::min<uint64_t>(day_files.size(), i + 1 + kNightLag);
      while ((*day)->last_acknowledged() < lead && !failed) {
        if (std::chrono::steady_clock::now() > deadline) {
          std::lock_guard<std::mutex> lock(day_events.mutex);
          std::fprintf(stderr,
                       "night robot stalled before frame %zu: day acknowledged %llu, %zu events\n",
                       i + 1, static_cast<unsigned long long>((*day)->last_acknowledged()),
                       day_events.events.size());
          for (size_t k = 0; k < day_events.events.size() && k < 5; ++k) {
            std::fprintf(stderr, "  %s\n", day_events.events[k].ShortDebugString().c_str());
          }
          failed = true;
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      if (!failed && !(*night)->Send(frame_of(night_files[i], i + 1)).ok()) failed = true;
    }
    if (!(*night)->Finish().ok()) failed = true;
  });
  day_robot.join();
  night_robot.join();
  // Both sessions are finished. Wait (bounded) until the watcher has read as
  // many decisions as the robots got, then end the watch; a missing event
  // then shows up as a mismatch below rather than as a hang.
  int decisions = 0;
  for (RobotEvents* robot : {&day_events, &night_events}) {
    for (const NavigateEvent& e : robot->events) {
      decisions += e.has_place_learned() || e.has_place_recognized();
    }
  }
  const auto watch_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (watched_decisions < decisions && std::chrono::steady_clock::now() < watch_deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  watch_context.TryCancel();
  watcher.join();
  ASSERT_FALSE(failed) << "a robot's stream failed or stalled";

  std::set<std::string> learned_by_day, learned_by_night;
  for (const NavigateEvent& e : day_events.events) {
    if (e.has_place_learned()) learned_by_day.insert(e.place_learned().place());
  }
  int night_recognitions = 0;
  for (const NavigateEvent& e : night_events.events) {
    if (e.has_place_learned()) learned_by_night.insert(e.place_learned().place());
    if (!e.has_place_recognized()) continue;
    ++night_recognitions;
    EXPECT_EQ(learned_by_day.count(e.place_recognized().place()), 1u)
        << "night recognised " << e.place_recognized().place()
        << ", which the day robot never learned";
  }
  // Which recognitions are right: against the ground truth, not only "some
  // place the day robot learned".
  const DecidedFrames day_frames = FramesOfDecisions(day_events.events);
  const DecidedFrames night_frames = FramesOfDecisions(night_events.events);
  int right = 0;
  for (const auto& [place, frames] : night_frames.recognized) {
    const auto it = day_frames.learned.find(place);
    const bool is_right = it != day_frames.learned.end() && RightRecognition(frames, it->second);
    right += is_right;
    EXPECT_TRUE(is_right) << "night frames " << (frames.empty() ? 0 : frames.front()) << "-"
                          << (frames.empty() ? 0 : frames.back()) << " recognised as " << place
                          << ", which the day robot did not learn at those frames";
  }
  int day_recognitions = 0;
  for (const NavigateEvent& e : day_events.events) day_recognitions += e.has_place_recognized();
  EXPECT_GE(night_recognitions, 1);
  // In a shared map the day robot may itself recognise a place the night
  // robot learned first (the same spot), so only the night side is pinned.
  std::printf(
      "day learned %zu places, recognised %d; night learned %zu, recognised %d (%d right)\n",
      learned_by_day.size(), day_recognitions, learned_by_night.size(), night_recognitions, right);

  // The watcher saw each robot's learn/recognise events, with its robot id.
  std::map<std::string, std::multiset<std::string>> seen;  // robot -> "L place" / "R place"
  for (const NavigateEvent& e : watched) {
    if (e.has_place_learned()) seen[e.robot_id()].insert("L " + e.place_learned().place());
    if (e.has_place_recognized()) seen[e.robot_id()].insert("R " + e.place_recognized().place());
  }
  for (auto* robot : {&day_events, &night_events}) {
    std::multiset<std::string> own;
    for (const NavigateEvent& e : robot->events) {
      if (e.has_place_learned()) own.insert("L " + e.place_learned().place());
      if (e.has_place_recognized()) own.insert("R " + e.place_recognized().place());
    }
    const std::string id = robot == &day_events ? "day" : "night";
    EXPECT_EQ(seen[id], own) << "watcher's view of robot " << id;
  }
}

}  // namespace
}  // namespace topos::testing
