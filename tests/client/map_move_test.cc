// Moving a map between two real topos-server processes over loopback gRPC
// (client/map_move.h, `topos-client move-map`, SetMapState): a robot
// streaming during the move gets FAILED_PRECONDITION naming the map and
// resumes on the new server, which has every place; the old copy refuses
// every write (Navigate, CreateMap, ImportMap; DeleteMap while moving) and
// keeps serving reads; a failed move leaves the map writable where it was;
// the state survives a restart.
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/client/cli_runner.h"
#include "tests/scripting/server_process.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;
using v1::NavigateEvent;

std::unique_ptr<v1::Topos::Stub> StubFor(const ServerProcess& server) {
  return v1::Topos::NewStub(
      grpc::CreateChannel(server.target(), grpc::InsecureChannelCredentials()));
}

grpc::Status GetMap(v1::Topos::Stub* stub, const std::string& map, v1::Map* out) {
  grpc::ClientContext context;
  v1::GetMapRequest request;
  request.set_name("maps/" + map);
  return stub->GetMap(&context, request, out);
}

grpc::Status SetState(v1::Topos::Stub* stub, const std::string& map, v1::MapState state,
                      v1::Map* out = nullptr) {
  grpc::ClientContext context;
  v1::SetMapStateRequest request;
  request.set_name("maps/" + map);
  request.set_state(state);
  request.set_reason("by the test");
  v1::Map ignored;
  return stub->SetMapState(&context, request, out != nullptr ? out : &ignored);
}

grpc::Status DeleteMap(v1::Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  v1::DeleteMapRequest request;
  request.set_name("maps/" + map);
  v1::DeleteMapResponse response;
  return stub->DeleteMap(&context, request, &response);
}

grpc::Status CreateMap(v1::Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  v1::CreateMapRequest request;
  request.set_map_id(map);
  v1::Map response;
  return stub->CreateMap(&context, request, &response);
}

// (name, member count) of every place, in id order.
std::vector<std::pair<std::string, int>> Places(v1::Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  v1::ListPlacesRequest request;
  request.set_parent("maps/" + map);
  request.set_page_size(1000);
  v1::ListPlacesResponse response;
  grpc::Status s = stub->ListPlaces(&context, request, &response);
  EXPECT_TRUE(s.ok()) << s.error_message();
  std::vector<std::pair<std::string, int>> out;
  for (const v1::Place& place : response.places()) {
    out.emplace_back(place.name(), place.member_count());
  }
  return out;
}

// ExportMap of `map` from `from` streamed into ImportMap of `map` on `to`.
grpc::Status Relay(v1::Topos::Stub* from, v1::Topos::Stub* to, const std::string& map) {
  grpc::ClientContext export_context;
  v1::ExportMapRequest export_request;
  export_request.set_name("maps/" + map);
  auto reader = from->ExportMap(&export_context, export_request);
  grpc::ClientContext import_context;
  v1::Map imported;
  auto writer = to->ImportMap(&import_context, &imported);
  v1::ImportMapRequest request;
  request.mutable_target()->set_map_id(map);
  writer->Write(request);
  while (reader->Read(request.mutable_chunk())) writer->Write(request);
  EXPECT_TRUE(reader->Finish().ok());
  writer->WritesDone();
  return writer->Finish();
}

// A robot streaming descriptor frames into a map at a steady pace on its
// own threads, until the server ends the stream or it runs out of frames.
class StreamingRobot {
 public:
  StreamingRobot(v1::Topos::Stub* stub, const v1::OpenSession& open,
                 std::vector<v1::Frame> frames)
      : frames_(std::move(frames)) {
    stream_ = stub->Navigate(&context_);
    v1::NavigateRequest request;
    *request.mutable_open() = open;
    stream_->Write(request);
    reader_ = std::thread([this] {
      NavigateEvent event;
      while (stream_->Read(&event)) {
        absl::MutexLock lock(&mutex_);
        if (event.has_session_opened()) resume_token_ = event.session_opened().resume_token();
        if (event.has_acknowledgement()) acknowledged_ = event.acknowledgement().sequence_number();
      }
      absl::MutexLock lock(&mutex_);
      read_done_ = true;
    });
    writer_ = std::thread([this] {
      for (const v1::Frame& frame : frames_) {
        {
          absl::MutexLock lock(&mutex_);
          if (read_done_) return;
        }
        v1::NavigateRequest request;
        *request.mutable_frame() = frame;
        if (!stream_->Write(request)) return;
        std::this_thread::sleep_for(std::chrono::milliseconds(15));
      }
      stream_->WritesDone();
    });
  }

  ~StreamingRobot() {
    context_.TryCancel();
    if (writer_.joinable()) writer_.join();
    if (reader_.joinable()) reader_.join();
  }

  // Waits until `n` frames are acknowledged (false after 60 s).
  bool WaitForAcknowledged(uint64_t n) {
    absl::MutexLock lock(&mutex_);
    auto done = [this, n] { return acknowledged_ >= n || read_done_; };
    mutex_.AwaitWithTimeout(absl::Condition(&done), absl::Seconds(60));
    return acknowledged_ >= n;
  }

  // Joins both threads and returns the stream's status.
  grpc::Status Finish() {
    writer_.join();
    reader_.join();
    return stream_->Finish();
  }

  std::string resume_token() {
    absl::MutexLock lock(&mutex_);
    return resume_token_;
  }
  uint64_t acknowledged() {
    absl::MutexLock lock(&mutex_);
    return acknowledged_;
  }

 private:
  const std::vector<v1::Frame> frames_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::NavigateRequest, NavigateEvent>> stream_;
  absl::Mutex mutex_;
  std::string resume_token_ ABSL_GUARDED_BY(mutex_);
  uint64_t acknowledged_ ABSL_GUARDED_BY(mutex_) = 0;
  bool read_done_ ABSL_GUARDED_BY(mutex_) = false;
  std::thread reader_;
  std::thread writer_;
};

class MapMoveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (access(ClientBinaryPath().c_str(), X_OK) != 0) GTEST_SKIP() << "topos-client is not built";
    for (int i = 0; i < 2; ++i) {
      auto server = ServerProcess::Start(ServerBinaryPath(), DataDir(i), {"--worker-threads", "2"});
      if (absl::IsNotFound(server.status())) GTEST_SKIP() << "topos-server is not built";
      ASSERT_TRUE(server.ok()) << server.status();
      servers_[i] = std::move(*server);
      stubs_[i] = StubFor(*servers_[i]);
    }
  }

  std::string DataDir(int i) const { return (scratch_.path() / absl::StrCat("db", i)).string(); }

  // Creates `map` on server `i` and streams a walk of four places into it.
  uint64_t MapWithPlaces(int i, const std::string& map) {
    const v1::Map created = CreateTestMap(stubs_[i].get(), map);
    SessionResult run =
        RunSession(stubs_[i].get(), OpenFor("maps/" + map, "surveyor"),
                   SyntheticRun({1, 2, 3, 4}, 12, 4, created.descriptor_fingerprint()));
    EXPECT_TRUE(run.status.ok()) << run.status.error_message();
    EXPECT_GE(run.Count(NavigateEvent::kPlaceLearned), 2);
    return created.descriptor_fingerprint();
  }

  CliResult Move(const std::string& map, std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {"--json", "move-map", map, "--from", servers_[0]->target(),
                                     "--to", servers_[1]->target()};
    args.insert(args.end(), extra.begin(), extra.end());
    return RunCli(args);
  }

  ScratchDir scratch_;
  std::unique_ptr<ServerProcess> servers_[2];
  std::unique_ptr<v1::Topos::Stub> stubs_[2];
};

TEST_F(MapMoveTest, RobotGetsAClearStatusAndTheNewServerHasEveryPlace) {
  const uint64_t fingerprint = MapWithPlaces(0, "lab");
  v1::Topos::Stub* old_server = stubs_[0].get();
  v1::Topos::Stub* new_server = stubs_[1].get();

  // A second robot is mid-stream when the move starts.
  // Long enough to outlast the move on a loaded machine; it ends with it.
  std::vector<int> ids;
  for (int id = 5; id < 45; ++id) ids.push_back(id);
  const std::vector<v1::Frame> walk = SyntheticRun(ids, 12, 4, fingerprint);
  auto robot = std::make_unique<StreamingRobot>(old_server, OpenFor("maps/lab", "rover"), walk);
  ASSERT_TRUE(robot->WaitForAcknowledged(8));

  CliResult moved = Move("lab");
  ASSERT_EQ(moved.exit_code, 0) << moved.err;
  EXPECT_THAT(moved.out, HasSubstr("\"sourceDeleted\":false"));

  // The robot's stream ended with a status that says what happened.
  const grpc::Status ended = robot->Finish();
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << ended.error_message();
  EXPECT_THAT(ended.error_message(), HasSubstr("maps/lab"));
  EXPECT_THAT(ended.error_message(), HasSubstr("is being moved off this server"));
  const std::string token = robot->resume_token();
  const uint64_t acknowledged = robot->acknowledged();
  ASSERT_FALSE(token.empty());
  robot.reset();

  // Every place, with the same members, on the new server; the old copy is
  // read-only, says where the map went, and still serves reads.
  const auto places = Places(old_server, "lab");
  ASSERT_GE(places.size(), 2u);
  EXPECT_EQ(Places(new_server, "lab"), places);
  v1::Map old_copy;
  ASSERT_TRUE(GetMap(old_server, "lab", &old_copy).ok());
  EXPECT_EQ(old_copy.state(), v1::MAP_STATE_READ_ONLY);
  EXPECT_THAT(old_copy.state_reason(), HasSubstr(servers_[1]->target()));
  v1::Map new_copy;
  ASSERT_TRUE(GetMap(new_server, "lab", &new_copy).ok());
  EXPECT_EQ(new_copy.state(), v1::MAP_STATE_ACTIVE);
  EXPECT_EQ(new_copy.place_count(), old_copy.place_count());

  // Every write on the old copy is refused, naming the map.
  SessionResult fresh = RunSession(old_server, OpenFor("maps/lab", "late"), walk);
  EXPECT_EQ(fresh.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(fresh.status.error_message(), HasSubstr("maps/lab is read-only"));
  v1::OpenSession resume = OpenFor("maps/lab", "rover");
  resume.set_resume_token(token);
  SessionResult resumed_old = RunSession(old_server, resume, {});
  EXPECT_EQ(resumed_old.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  const grpc::Status create = CreateMap(old_server, "lab");
  EXPECT_EQ(create.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(create.error_message(), HasSubstr("maps/lab"));
  const grpc::Status import = Relay(new_server, old_server, "lab");
  EXPECT_EQ(import.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << import.error_message();
  EXPECT_THAT(import.error_message(), HasSubstr("maps/lab"));
  EXPECT_EQ(Places(old_server, "lab"), places);

  // The robot resumes its session on the new server (it came with the
  // archive) from its last acknowledged frame, and goes on learning there.
  std::vector<v1::Frame> rest;
  for (const v1::Frame& frame : walk) {
    if (frame.sequence_number() > acknowledged && rest.size() < 64) rest.push_back(frame);
  }
  SessionResult resumed = RunSession(new_server, resume, rest);
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  ASSERT_FALSE(resumed.events.empty());
  EXPECT_TRUE(resumed.events[0].session_opened().resumed());
  EXPECT_EQ(resumed.events[0].session_opened().last_processed_sequence_number(), acknowledged);
  EXPECT_GT(Places(new_server, "lab").size(), places.size());

  // A read-only copy may be deleted (after the proxy routes elsewhere).
  EXPECT_TRUE(DeleteMap(old_server, "lab").ok());
}

TEST_F(MapMoveTest, AFailedMoveLeavesTheMapWritableWhereItWas) {
  const uint64_t fingerprint = MapWithPlaces(0, "dup");
  CreateTestMap(stubs_[1].get(), "dup");  // the destination already has one

  CliResult moved = Move("dup");
  EXPECT_EQ(moved.exit_code, 5) << moved.out << moved.err;  // ALREADY_EXISTS
  EXPECT_THAT(moved.err, HasSubstr("ImportMap into"));
  v1::Map map;
  ASSERT_TRUE(GetMap(stubs_[0].get(), "dup", &map).ok());
  EXPECT_EQ(map.state(), v1::MAP_STATE_ACTIVE);
  EXPECT_TRUE(map.state_reason().empty());
  SessionResult run = RunSession(stubs_[0].get(), OpenFor("maps/dup", "again"),
                                 SyntheticRun({11, 12}, 12, 4, fingerprint, 1));
  EXPECT_TRUE(run.status.ok()) << run.status.error_message();
}

TEST_F(MapMoveTest, AMovingMapCannotBeDeletedOrMovedTwice) {
  MapWithPlaces(0, "m");
  v1::Topos::Stub* stub = stubs_[0].get();
  v1::Map map;
  ASSERT_TRUE(SetState(stub, "m", v1::MAP_STATE_MOVING, &map).ok());
  EXPECT_EQ(map.state(), v1::MAP_STATE_MOVING);
  EXPECT_EQ(map.state_reason(), "by the test");

  const grpc::Status deleted = DeleteMap(stub, "m");
  EXPECT_EQ(deleted.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(deleted.error_message(), HasSubstr("maps/m is being moved"));
  const grpc::Status twice = SetState(stub, "m", v1::MAP_STATE_MOVING);
  EXPECT_EQ(twice.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  CliResult second = Move("m");
  EXPECT_EQ(second.exit_code, 9) << second.err;  // FAILED_PRECONDITION
  EXPECT_THAT(second.err, HasSubstr("one move at a time"));
  const grpc::Status unspecified = SetState(stub, "m", v1::MAP_STATE_UNSPECIFIED);
  EXPECT_EQ(unspecified.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(unspecified.error_message(), HasSubstr("state"));
  const grpc::Status unknown = SetState(stub, "nowhere", v1::MAP_STATE_ACTIVE);
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::NOT_FOUND);

  // Ended by hand (topos-client maps set-state), then moved for good.
  CliResult active = RunCli({"--server", servers_[0]->target(), "maps", "set-state", "m", "active"});
  ASSERT_EQ(active.exit_code, 0) << active.err;
  const auto places = Places(stub, "m");
  CliResult moved = Move("m", {"--delete-source"});
  ASSERT_EQ(moved.exit_code, 0) << moved.err;
  EXPECT_THAT(moved.out, HasSubstr("\"sourceDeleted\":true"));
  EXPECT_EQ(GetMap(stub, "m", &map).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Places(stubs_[1].get(), "m"), places);
}

TEST_F(MapMoveTest, TheStateSurvivesARestart) {
  const uint64_t fingerprint = MapWithPlaces(0, "kept");
  ASSERT_TRUE(SetState(stubs_[0].get(), "kept", v1::MAP_STATE_READ_ONLY).ok());
  servers_[0]->KillAndWait(SIGKILL);
  auto restarted = ServerProcess::Start(ServerBinaryPath(), DataDir(0), {"--worker-threads", "2"});
  ASSERT_TRUE(restarted.ok()) << restarted.status();
  servers_[0] = std::move(*restarted);
  stubs_[0] = StubFor(*servers_[0]);

  v1::Map map;
  ASSERT_TRUE(GetMap(stubs_[0].get(), "kept", &map).ok());
  EXPECT_EQ(map.state(), v1::MAP_STATE_READ_ONLY);
  SessionResult run = RunSession(stubs_[0].get(), OpenFor("maps/kept", "after"),
                                 SyntheticRun({1}, 12, 4, fingerprint));
  EXPECT_EQ(run.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(run.status.error_message(), HasSubstr("maps/kept is read-only"));
}

}  // namespace
}  // namespace topos::testing
