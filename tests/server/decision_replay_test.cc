// Decisions are delivered at least once across a crash, against the real
// topos-server binary: a place is committed, the server is SIGKILLed before
// the robot read its PlaceLearned, and the resumed session sends the
// decision again (same decision_id, `replayed`); the client library hands
// each decision to the application exactly once.
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "client/navigation_client.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;
using topos::v1::NavigateRequest;

constexpr char kMap[] = "maps/replay";

std::unique_ptr<ServerProcess> StartServer(const std::string& data_dir,
                                           std::vector<std::string> flags = {}) {
  flags.insert(flags.begin(), {"--worker-threads", "2"});
  auto server = ServerProcess::Start(ServerBinaryPath(), data_dir, flags);
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? *std::move(server) : nullptr;
}

int64_t PlaceCount(topos::v1::Topos::Stub* stub) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  topos::v1::GetMapRequest request;
  request.set_name(kMap);
  topos::v1::Map map;
  const grpc::Status status = stub->GetMap(&context, request, &map);
  return status.ok() ? map.place_count() : -1;
}

// Polls GetMap on a channel of its own until the map holds a place
// (committed to RocksDB), then SIGKILLs `server`. The 60 s only guard
// against a hang.
void KillOnceAPlaceIsCommitted(ServerProcess* server) {
  auto watcher = Connect(server->port());
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (PlaceCount(watcher.get()) < 1 && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_GE(PlaceCount(watcher.get()), 1);
  const int wait_status = server->KillAndWait(SIGKILL);
  ASSERT_TRUE(WIFSIGNALED(wait_status) && WTERMSIG(wait_status) == SIGKILL);
}

std::vector<std::string> PlaceNames(topos::v1::Topos::Stub* stub) {
  grpc::ClientContext context;
  topos::v1::ListPlacesRequest request;
  request.set_parent(kMap);
  request.set_page_size(1000);
  topos::v1::ListPlacesResponse response;
  EXPECT_TRUE(stub->ListPlaces(&context, request, &response).ok());
  std::vector<std::string> names;
  for (const auto& place : response.places()) names.push_back(place.name());
  return names;
}

// Opens `open` (a resume), half-closes at once and returns every event.
SessionResult ResumeOnly(topos::v1::Topos::Stub* stub, const topos::v1::OpenSession& open) {
  return RunSessionRetryingAborted(stub, open, {}, std::chrono::seconds(30));
}

TEST(DecisionReplayTest, ADecisionCommittedBeforeAKillIsSentAgainOnResume) {
  ScratchDir dir;
  const std::string data_dir = (dir.path() / "db").string();
  auto server = StartServer(data_dir);
  ASSERT_NE(server, nullptr);
  auto stub = Connect(server->port());
  const topos::v1::Map map = CreateTestMap(stub.get(), "replay");
  // Place 0, a transition and a few frames of place 1: place 0 closes.
  const auto frames = SyntheticRun({0, 1}, 20, 6, map.descriptor_fingerprint());

  // The robot sends and reads nothing but SessionOpened; the place is
  // committed (GetMap counts it), then the server dies.
  std::string token;
  {
    grpc::ClientContext context;
    auto stream = stub->Navigate(&context);
    NavigateRequest open;
    *open.mutable_open() = OpenFor(kMap, "robot");
    ASSERT_TRUE(stream->Write(open));
    NavigateEvent opened;
    ASSERT_TRUE(stream->Read(&opened));
    ASSERT_TRUE(opened.has_session_opened());
    token = opened.session_opened().resume_token();
    for (size_t i = 0; i < 32; ++i) {
      NavigateRequest request;
      *request.mutable_frame() = frames[i];
      ASSERT_TRUE(stream->Write(request));
    }
    ASSERT_NO_FATAL_FAILURE(KillOnceAPlaceIsCommitted(server.get()));
    context.TryCancel();  // what was in flight is never read: lost with the robot's link
  }

  server = StartServer(data_dir);
  ASSERT_NE(server, nullptr);
  stub = Connect(server->port());
  const std::vector<std::string> places = PlaceNames(stub.get());
  ASSERT_FALSE(places.empty());

  // The robot saw no decision: it resumes with last_decision_id 0.
  topos::v1::OpenSession resume = OpenFor(kMap, "robot");
  resume.set_resume_token(token);
  SessionResult first = ResumeOnly(stub.get(), resume);
  ASSERT_TRUE(first.status.ok()) << first.status.error_message();
  ASSERT_FALSE(first.events.empty());
  ASSERT_TRUE(first.events[0].has_session_opened());
  std::vector<NavigateEvent> replayed;
  for (const auto& e : first.events) {
    if (e.replayed()) replayed.push_back(e);
  }
  ASSERT_EQ(replayed.size(), places.size()) << "every committed decision is sent again";
  uint64_t last = 0;
  for (size_t i = 0; i < replayed.size(); ++i) {
    const NavigateEvent& e = replayed[i];
    ASSERT_TRUE(e.has_place_learned() || e.has_place_recognized()) << e.DebugString();
    EXPECT_GT(e.decision_id(), last) << "in order";
    last = e.decision_id();
    EXPECT_EQ(e.robot_id(), "robot");
    EXPECT_EQ(e.session(), first.events[0].session_opened().session());
    if (e.has_place_learned()) {
      EXPECT_EQ(e.place_learned().place(), places[i]);
    }
  }

  // (The half-close closed the rest of the walk into a place: a live
  // decision, not replayed.) Told the last decision it has, the server
  // sends nothing again.
  for (const auto& e : first.events) last = std::max(last, e.decision_id());
  resume.set_last_decision_id(last);
  SessionResult second = ResumeOnly(stub.get(), resume);
  ASSERT_TRUE(second.status.ok()) << second.status.error_message();
  for (const auto& e : second.events) EXPECT_FALSE(e.replayed()) << e.DebugString();
}

TEST(DecisionReplayTest, TheClientLibraryDeliversEachDecisionOnceAcrossAKill) {
  ScratchDir dir;
  const std::string data_dir = (dir.path() / "db").string();
  auto server = StartServer(data_dir);
  ASSERT_NE(server, nullptr);
  const int port = server->port();
  auto stub = Connect(port);
  const topos::v1::Map map = CreateTestMap(stub.get(), "replay");
  const auto frames = SyntheticRun({0, 1, 2, 3}, 20, 6, map.descriptor_fingerprint());

  client::ClientOptions options;
  options.reconnect_budget = std::chrono::seconds(60);
  auto navigation = client::NavigationClient::Create("127.0.0.1:" + std::to_string(port), options);
  ASSERT_TRUE(navigation.ok()) << navigation.status();
  std::mutex mu;
  std::condition_variable cv;
  std::map<uint64_t, int> delivered;  // decision_id -> times the application got it
  std::set<std::string> learned;
  bool hold = true;            // the application is busy: it reads nothing more for now
  int replayed_delivered = 0;  // decisions that reached the application only by the replay
  auto session = (*navigation)->OpenSession("replay", "robot", [&](const NavigateEvent& e) {
    std::unique_lock<std::mutex> lock(mu);
    cv.notify_all();
    // Stalls on the first frame's result, before any decision was read.
    cv.wait(lock, [&] { return !hold; });
    if (e.decision_id() != 0) ++delivered[e.decision_id()];
    replayed_delivered += e.replayed();
    if (e.has_place_learned()) learned.insert(e.place_learned().place());
  });
  ASSERT_TRUE(session.ok()) << session.status();
  const size_t first_half = 60;  // place 0 and 1 close within it
  std::thread sender([&] {
    for (size_t i = 0; i < first_half; ++i) ASSERT_TRUE((*session)->Send(frames[i]).ok());
  });
  // Committed while the application holds its reader; then the kill.
  ASSERT_NO_FATAL_FAILURE(KillOnceAPlaceIsCommitted(server.get()));
  // The same port again, so the library's reconnect finds it.
  server = StartServer(data_dir, {"--listen", "127.0.0.1:" + std::to_string(port)});
  ASSERT_NE(server, nullptr);
  {
    std::lock_guard<std::mutex> lock(mu);
    hold = false;
  }
  cv.notify_all();
  sender.join();
  for (size_t i = first_half; i < frames.size(); ++i) ASSERT_TRUE((*session)->Send(frames[i]).ok());
  ASSERT_TRUE((*session)->Finish().ok());
  EXPECT_GE((*session)->reconnects(), 1);
  session->reset();

  stub = Connect(server->port());
  const std::vector<std::string> places = PlaceNames(stub.get());
  std::lock_guard<std::mutex> lock(mu);
  EXPECT_EQ(learned, std::set<std::string>(places.begin(), places.end()))
      << "every place learned reached the application";
  for (const auto& [id, times] : delivered) EXPECT_EQ(times, 1) << "decision " << id;
  EXPECT_GE(delivered.size(), places.size());
  std::printf("%zu decisions delivered, %d of them by the replay after the kill\n",
              delivered.size(), replayed_delivered);
}

}  // namespace
}  // namespace topos::testing
