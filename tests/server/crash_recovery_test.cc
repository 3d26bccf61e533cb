// SIGKILL crash recovery of the real topos-server binary: a robot streams
// frames through the client library, the server is killed without warning
// after the k-th acknowledgement, restarted on the same data directory (on a
// new port), the session is resumed with its token and the stream finished.
// The resulting map must equal that of a clean, uninterrupted run.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <condition_variable>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "client/navigation_client.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

constexpr char kMapId[] = "crash";
constexpr char kRobot[] = "robot-k";
// Frames of the GardensPoint walk used (the server decodes each JPEG).
constexpr size_t kGardensPointFrames = 120;

// Six places of 20 coherent frames, each followed by 6 transition frames:
// 156 frames, and (with the default checkpoint interval of 16) an
// acknowledgement every few frames.
std::vector<topos::v1::Frame> Stream(uint64_t fingerprint) {
  return SyntheticRun({0, 1, 2, 3, 4, 5}, 20, 6, fingerprint);
}

// One place as the test compares it: its name and member sequence numbers.
using PlaceMembers = std::map<std::string, std::vector<uint64_t>>;

PlaceMembers ListAll(topos::v1::Topos::Stub* stub) {
  PlaceMembers places;
  std::string token;
  do {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    topos::v1::ListPlacesRequest request;
    request.set_parent(std::string("maps/") + kMapId);
    request.set_page_size(3);
    request.set_page_token(token);
    request.set_view(topos::v1::PLACE_VIEW_FULL);
    topos::v1::ListPlacesResponse response;
    const grpc::Status status = stub->ListPlaces(&context, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    if (!status.ok()) break;
    for (const auto& place : response.places()) {
      EXPECT_EQ(place.members_size(), place.member_count()) << place.name();
      auto& members = places[place.name()];
      for (const auto& member : place.members()) members.push_back(member.sequence_number());
    }
    token = response.next_page_token();
  } while (!token.empty());
  return places;
}

int64_t FrameCount(topos::v1::Topos::Stub* stub) {
  grpc::ClientContext context;
  topos::v1::GetMapRequest request;
  request.set_name(std::string("maps/") + kMapId);
  topos::v1::Map map;
  const grpc::Status status = stub->GetMap(&context, request, &map);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return map.frame_count();
}

std::unique_ptr<ServerProcess> StartServer(const std::string& data_dir) {
  auto server = ServerProcess::Start(ServerBinaryPath(), data_dir, {"--worker-threads", "2"});
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? *std::move(server) : nullptr;
}

// Creates the map through the client library; returns its fingerprint.
uint64_t CreateMap(client::NavigationClient* navigation) {
  auto map = navigation->GetOrCreateMap(kMapId, topos::v1::MapConfig());
  EXPECT_TRUE(map.ok()) << map.status();
  return map.ok() ? map->descriptor_fingerprint() : 0;
}

// Runs `frames` (made from the map's descriptor fingerprint) once cleanly,
// then once per kill point with a SIGKILL after that many acknowledgements,
// and checks that every crashed run ends with the clean run's map.
void CheckCrashRecovery(const std::function<std::vector<topos::v1::Frame>(uint64_t)>& make_frames,
                        const std::vector<int>& kill_points, size_t min_places) {
  // The reference: the same frames into a fresh data directory, no crash.
  PlaceMembers clean_places;
  int64_t clean_frames = 0;
  std::vector<topos::v1::Frame> frames;
  {
    ScratchDir dir;
    auto server = StartServer((dir.path() / "db").string());
    ASSERT_NE(server, nullptr);
    auto navigation = client::NavigationClient::Create(server->target());
    ASSERT_TRUE(navigation.ok()) << navigation.status();
    frames = make_frames(CreateMap(navigation->get()));
    auto session = (*navigation)->OpenSession(kMapId, kRobot, nullptr);
    ASSERT_TRUE(session.ok()) << session.status();
    for (const auto& frame : frames) ASSERT_TRUE((*session)->Send(frame).ok());
    ASSERT_TRUE((*session)->Finish().ok());
    auto stub = Connect(server->port());
    clean_places = ListAll(stub.get());
    clean_frames = FrameCount(stub.get());
  }
  ASSERT_GE(clean_places.size(), min_places) << "the stream should learn several places";
  std::printf("clean run: %zu places from %lld frames\n", clean_places.size(),
              static_cast<long long>(clean_frames));
  ASSERT_EQ(clean_frames, static_cast<int64_t>(frames.size()));

  for (const int kill_after_ack : kill_points) {
    SCOPED_TRACE("SIGKILL after acknowledgement " + std::to_string(kill_after_ack));
    ScratchDir dir;
    const std::string data_dir = (dir.path() / "db").string();
    auto server = StartServer(data_dir);
    ASSERT_NE(server, nullptr);

    // Phase 1: stream through the client library until the k-th ack, then
    // SIGKILL. The main thread stops sending once the ack arrived so that no
    // Send is in flight when the server dies.
    std::mutex mu;
    std::condition_variable cv;
    int acks = 0;
    uint64_t last_ack = 0;
    std::set<std::string> learned_before_kill;
    std::string token;
    {
      auto navigation = client::NavigationClient::Create(server->target());
      ASSERT_TRUE(navigation.ok()) << navigation.status();
      ASSERT_EQ(make_frames(CreateMap(navigation->get())).size(), frames.size());
      auto session = (*navigation)->OpenSession(kMapId, kRobot, [&](const NavigateEvent& event) {
        std::lock_guard<std::mutex> lock(mu);
        if (acks >= kill_after_ack) return;  // after the kill point: not "received"
        if (event.has_place_learned()) learned_before_kill.insert(event.place_learned().place());
        if (event.has_acknowledgement()) {
          ++acks;
          last_ack = event.acknowledgement().sequence_number();
          cv.notify_all();
        }
      });
      ASSERT_TRUE(session.ok()) << session.status();
      token = (*session)->resume_token();
      for (const auto& frame : frames) {
        {
          std::lock_guard<std::mutex> lock(mu);
          if (acks >= kill_after_ack) break;
        }
        ASSERT_TRUE((*session)->Send(frame).ok());
      }
      {
        std::unique_lock<std::mutex> lock(mu);
        ASSERT_TRUE(
            cv.wait_for(lock, std::chrono::seconds(20), [&] { return acks >= kill_after_ack; }))
            << "only " << acks << " acknowledgements arrived";
      }
      const int wait_status = server->KillAndWait(SIGKILL);
      ASSERT_TRUE(WIFSIGNALED(wait_status) && WTERMSIG(wait_status) == SIGKILL);
      // The session's destructor cancels its stream; it does not reconnect.
    }
    ASSERT_FALSE(token.empty());
    ASSERT_LT(last_ack, frames.back().sequence_number()) << "the kill must be mid-stream";

    // Phase 2: restart on the same data directory. The port changes, which
    // the library's session cannot follow, so resume with the token here.
    server = StartServer(data_dir);
    ASSERT_NE(server, nullptr);
    auto stub = Connect(server->port());
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = stub->Navigate(&context);
    topos::v1::NavigateRequest open;
    *open.mutable_open() = OpenFor(std::string("maps/") + kMapId, kRobot);
    open.mutable_open()->set_resume_token(token);
    open.mutable_open()->set_last_acknowledged_sequence_number(last_ack);
    ASSERT_TRUE(stream->Write(open));
    NavigateEvent opened;
    ASSERT_TRUE(stream->Read(&opened));
    ASSERT_TRUE(opened.has_session_opened()) << opened.DebugString();
    EXPECT_TRUE(opened.session_opened().resumed());
    const uint64_t processed = opened.session_opened().last_processed_sequence_number();
    EXPECT_GE(processed, last_ack) << "an acknowledged frame was not durable";
    std::vector<NavigateEvent> events;
    std::thread reader([&] {
      NavigateEvent event;
      while (stream->Read(&event)) events.push_back(event);
    });
    // Resend from a little before the last acknowledgement the client saw,
    // as a robot unsure of it would; the server must skip what it had
    // already stored as duplicates.
    const uint64_t first_resent = last_ack > 4 ? last_ack - 3 : 1;
    int resent = 0;
    for (const auto& frame : frames) {
      if (frame.sequence_number() < first_resent) continue;
      topos::v1::NavigateRequest request;
      *request.mutable_frame() = frame;
      if (!stream->Write(request)) break;
      ++resent;
    }
    stream->WritesDone();
    reader.join();
    const grpc::Status status = stream->Finish();
    ASSERT_TRUE(status.ok()) << status.error_message();
    int results = 0, duplicates = 0, errors = 0;
    for (const auto& event : events) {
      results += event.has_frame_result();
      errors += event.has_frame_error();
      duplicates += event.has_frame_result() &&
                    event.frame_result().status() == topos::v1::FRAME_STATUS_DUPLICATE;
    }
    EXPECT_EQ(results, resent);
    EXPECT_EQ(errors, 0);
    EXPECT_EQ(duplicates, static_cast<int>(processed - first_resent + 1));

    const PlaceMembers places = ListAll(stub.get());
    for (const auto& name : learned_before_kill) {
      EXPECT_EQ(places.count(name), 1u) << name << " was learned before the kill but is gone";
    }
    EXPECT_EQ(places, clean_places) << "the crashed run's map differs from the clean run's";
    EXPECT_EQ(FrameCount(stub.get()), clean_frames) << "frames lost or counted twice";
    std::printf(
        "kill after ack %d (seq %llu): %zu places learned before the kill, server had "
        "stored up to %llu, %d frames resent, %d duplicates\n",
        kill_after_ack, static_cast<unsigned long long>(last_ack), learned_before_kill.size(),
        static_cast<unsigned long long>(processed), resent, duplicates);
  }
}

class CrashRecoveryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (access(ServerBinaryPath().c_str(), X_OK) != 0) {
      GTEST_SKIP() << ServerBinaryPath() << " is not built; build the topos-server target";
    }
  }
};

TEST_F(CrashRecoveryTest, SigkillAfterAnAcknowledgementLosesAndDuplicatesNothing) {
  CheckCrashRecovery(Stream, {2, 5, 9}, 4);
}

// A resume token is stored before it is sent: SIGKILL right after the
// client read SessionOpened (no frame sent, so no checkpoint yet), and the
// token still resumes the session after the restart.
TEST_F(CrashRecoveryTest, ATokenTheClientReceivedSurvivesAnImmediateSigkill) {
  ScratchDir dir;
  const std::string data_dir = (dir.path() / "db").string();
  auto server = StartServer(data_dir);
  ASSERT_NE(server, nullptr);
  auto stub = Connect(server->port());
  const topos::v1::Map map = CreateTestMap(stub.get(), kMapId);
  std::string token;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = stub->Navigate(&context);
    topos::v1::NavigateRequest open;
    *open.mutable_open() = OpenFor(map.name(), kRobot);
    ASSERT_TRUE(stream->Write(open));
    NavigateEvent opened;
    ASSERT_TRUE(stream->Read(&opened));
    ASSERT_TRUE(opened.has_session_opened()) << opened.DebugString();
    token = opened.session_opened().resume_token();
    const int wait_status = server->KillAndWait(SIGKILL);
    ASSERT_TRUE(WIFSIGNALED(wait_status) && WTERMSIG(wait_status) == SIGKILL);
    context.TryCancel();
  }
  ASSERT_FALSE(token.empty());

  server = StartServer(data_dir);
  ASSERT_NE(server, nullptr);
  stub = Connect(server->port());
  topos::v1::OpenSession resume = OpenFor(map.name(), kRobot);
  resume.set_resume_token(token);
  const auto frames = SyntheticRun({0}, 20, 0, map.descriptor_fingerprint());
  SessionResult resumed = RunSession(stub.get(), resume, frames);
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  ASSERT_TRUE(resumed.events.front().has_session_opened());
  EXPECT_TRUE(resumed.events.front().session_opened().resumed());
  EXPECT_EQ(resumed.events.front().session_opened().last_processed_sequence_number(), 0u);
  EXPECT_EQ(resumed.Count(NavigateEvent::kFrameResult), static_cast<int>(frames.size()));
  EXPECT_EQ(resumed.Count(NavigateEvent::kPlaceLearned), 1);
}

// The same with camera frames: GardensPoint day_right JPEGs, decoded and
// described by the server (a kill can land in the middle of that work).
TEST_F(CrashRecoveryTest, SigkillDuringAGardensPointWalk) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const auto files = ListImages(gp / "day_right");
  ASSERT_GE(files.size(), kGardensPointFrames);
  std::vector<topos::v1::Frame> walk;
  for (size_t i = 0; i < kGardensPointFrames; ++i) {
    std::ifstream in(files[i], std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_FALSE(bytes.empty()) << files[i];
    topos::v1::Frame frame;
    frame.set_sequence_number(i + 1);
    frame.mutable_encoded_image()->set_data(std::move(bytes));
    frame.mutable_encoded_image()->set_width(960);
    frame.mutable_encoded_image()->set_height(540);
    walk.push_back(std::move(frame));
  }
  CheckCrashRecovery([&](uint64_t) { return walk; }, {3}, 1);
}

}  // namespace
}  // namespace topos::testing
