// A full disk, for real: the topos-server binary runs with its data
// directory on a small tmpfs of its own (a private mount namespace made with
// `unshare -Urm`, so nothing else on the machine sees the mount), the test
// fills that tmpfs with a filler file through /proc/<pid>/root until writes
// fail with ENOSPC, and later deletes the filler.
//
// While the disk is full: the write that fails ends the stream with
// RESOURCE_EXHAUSTED or UNAVAILABLE, no event is announced for it, nothing
// half-written is visible, reads and Recognize go on, and the metrics say
// writes fail. When space returns: the same server (no restart) resumes the
// session and learns again.
//
// Skipped where a user and mount namespace cannot be made.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <thread>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/server/navigate_test_util.h"
#include "tests/server/prometheus_lint.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

constexpr char kMap[] = "full";
constexpr char kTmpfsSize[] = "24m";

// Starts the server inside `unshare -Urm` with `mount_point` mounted as a
// fresh tmpfs of kTmpfsSize first: the script re-executes itself in the new
// namespaces, mounts, and execs the server (same pid throughout).
std::string WriteWrapper(const std::filesystem::path& dir, const std::filesystem::path& mount) {
  const std::filesystem::path script = dir / "in-small-tmpfs.sh";
  std::ofstream out(script);
  out << "#!/bin/sh\n"
      << "if [ \"$TOPOS_IN_NAMESPACE\" != 1 ]; then\n"
      << "  TOPOS_IN_NAMESPACE=1 exec unshare -Urm \"$0\" \"$@\"\n"
      << "fi\n"
      << "mount -t tmpfs -o size=" << kTmpfsSize << " tmpfs '" << mount.string()
      << "' || exit 3\n"
      << "exec '" << ServerBinaryPath() << "' \"$@\"\n";
  out.close();
  std::filesystem::permissions(script, std::filesystem::perms::owner_all);
  return script.string();
}

bool CanMountPrivateTmpfs(const std::filesystem::path& dir) {
  const std::string command = "unshare -Urm sh -c 'mount -t tmpfs -o size=1m tmpfs " +
                              dir.string() + "' >/dev/null 2>&1";
  return std::system(command.c_str()) == 0;
}

// Writes 1 MiB blocks to `path` until the filesystem refuses (ENOSPC);
// returns the bytes written.
int64_t FillUntilFull(const std::string& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  EXPECT_GE(fd, 0) << path << ": " << std::strerror(errno);
  if (fd < 0) return 0;
  const std::string block(1 << 20, 'x');
  int64_t written = 0;
  while (true) {
    const ssize_t n = ::write(fd, block.data(), block.size());
    if (n <= 0) {
      EXPECT_EQ(errno, ENOSPC) << std::strerror(errno);
      break;
    }
    written += n;
  }
  ::close(fd);
  return written;
}

struct StreamOutcome {
  std::string token;
  uint64_t last_ack = 0;
  uint64_t processed_at_open = 0;
  std::vector<std::string> learned;
  grpc::Status status;
};

// One Navigate stream: opens (or resumes with `token`), sends `frames` above
// the stored position, half-closes, reads everything.
StreamOutcome Stream(topos::v1::Topos::Stub* stub, const std::string& token,
                     const std::vector<topos::v1::Frame>& frames) {
  StreamOutcome outcome;
  outcome.token = token;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto stream = stub->Navigate(&context);
  topos::v1::NavigateRequest open;
  *open.mutable_open() = OpenFor(std::string("maps/") + kMap, "robot-f");
  open.mutable_open()->set_resume_token(token);
  stream->Write(open);
  NavigateEvent event;
  if (stream->Read(&event) && event.has_session_opened()) {
    outcome.token = event.session_opened().resume_token();
    outcome.processed_at_open = event.session_opened().last_processed_sequence_number();
    std::thread reader([&] {
      NavigateEvent e;
      while (stream->Read(&e)) {
        if (e.has_place_learned()) outcome.learned.push_back(e.place_learned().place());
        if (e.has_acknowledgement()) outcome.last_ack = e.acknowledgement().sequence_number();
      }
    });
    for (const auto& frame : frames) {
      if (frame.sequence_number() <= outcome.processed_at_open) continue;
      topos::v1::NavigateRequest request;
      *request.mutable_frame() = frame;
      if (!stream->Write(request)) break;
    }
    stream->WritesDone();
    reader.join();
  }
  outcome.status = stream->Finish();
  return outcome;
}

std::set<std::string> PlaceNames(topos::v1::Topos::Stub* stub) {
  grpc::ClientContext context;
  topos::v1::ListPlacesRequest request;
  request.set_parent(std::string("maps/") + kMap);
  request.set_page_size(1000);
  topos::v1::ListPlacesResponse response;
  const grpc::Status status = stub->ListPlaces(&context, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  std::set<std::string> names;
  for (const auto& place : response.places()) names.insert(place.name());
  return names;
}

// A query of a revisit of place 2.
topos::v1::RecognizeResponse Recognize(topos::v1::Topos::Stub* stub, const std::string& map,
                                       uint64_t fingerprint) {
  grpc::ClientContext context;
  topos::v1::RecognizeRequest request;
  request.set_map(map);
  for (const auto& frame : SyntheticRun({2}, 12, 0, fingerprint, 5000)) {
    *request.add_frames() = frame;
  }
  topos::v1::RecognizeResponse response;
  const grpc::Status status = stub->Recognize(&context, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response;
}

TEST(FullDiskTest, AFullDiskRefusesWritesKeepsReadsAndRecoversWhenSpaceReturns) {
  if (access(ServerBinaryPath().c_str(), X_OK) != 0) GTEST_SKIP() << "topos-server not built";
  ScratchDir dir;
  const std::filesystem::path mount = dir.path() / "small";
  std::filesystem::create_directories(mount);
  if (!CanMountPrivateTmpfs(mount)) {
    GTEST_SKIP() << "cannot mount a tmpfs in a private user+mount namespace (unshare -Urm)";
  }
  auto server = ServerProcess::Start(WriteWrapper(dir.path(), mount), (mount / "db").string(),
                                     {"--worker-threads", "2", "--metrics-listen", "127.0.0.1:0",
                                      "--min-free-disk-bytes", std::to_string(4 << 20)});
  ASSERT_TRUE(server.ok()) << server.status();
  const std::string inside = "/proc/" + std::to_string((*server)->pid()) + "/root" + mount.string();
  ASSERT_TRUE(std::filesystem::exists(inside + "/db")) << "the data directory is not on the tmpfs";
  auto stub = Connect((*server)->port());
  const topos::v1::Map map = CreateTestMap(stub.get(), kMap);
  const uint64_t fingerprint = map.descriptor_fingerprint();

  // A first walk learns four places while there is space.
  const StreamOutcome first =
      Stream(stub.get(), "", SyntheticRun({0, 1, 2, 3}, 20, 6, fingerprint));
  ASSERT_TRUE(first.status.ok()) << first.status.error_message();
  ASSERT_EQ(first.learned.size(), 4u);

  // A second session opens (its record is stored), then the disk fills up
  // and the robot walks on.
  const auto walk = SyntheticRun({4, 5, 6, 7}, 20, 6, fingerprint);
  StreamOutcome second = Stream(stub.get(), "", {});
  ASSERT_TRUE(second.status.ok()) << second.status.error_message();
  const topos::v1::RecognizeResponse recognized_with_space =
      Recognize(stub.get(), map.name(), fingerprint);
  const int64_t filled = FillUntilFull(inside + "/filler");
  EXPECT_GT(filled, 0);
  const StreamOutcome refused = Stream(stub.get(), second.token, walk);
  EXPECT_TRUE(refused.status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED ||
              refused.status.error_code() == grpc::StatusCode::UNAVAILABLE)
      << "code " << refused.status.error_code() << ": " << refused.status.error_message();
  std::printf("full disk (%lld MiB filler): stream ended with code %d: %s; %zu places announced "
              "before the refusal, acknowledged up to %llu\n",
              static_cast<long long>(filled >> 20), refused.status.error_code(),
              refused.status.error_message().c_str(), refused.learned.size(),
              static_cast<unsigned long long>(refused.last_ack));

  // Reads go on, and show exactly the announced places (nothing half-written).
  std::set<std::string> announced(first.learned.begin(), first.learned.end());
  announced.insert(refused.learned.begin(), refused.learned.end());
  EXPECT_EQ(PlaceNames(stub.get()), announced);
  {
    grpc::ClientContext context;
    topos::v1::GetMapRequest request;
    request.set_name(map.name());
    topos::v1::Map got;
    ASSERT_TRUE(stub->GetMap(&context, request, &got).ok());
    EXPECT_EQ(got.place_count(), static_cast<int64_t>(announced.size()));
  }
  EXPECT_EQ(Recognize(stub.get(), map.name(), fingerprint).DebugString(),
            recognized_with_space.DebugString());
  // The operator can see it.
  std::string content_type;
  absl::StatusOr<std::string> metrics = HttpGet((*server)->metrics_port(), "/metrics", &content_type);
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_NE(metrics->find("topos_db_write_errors_total"), std::string::npos);
  EXPECT_EQ(metrics->find("topos_db_write_errors_total 0\n"), std::string::npos)
      << "a failed write is not counted";

  // Space returns: the same server resumes the session and learns the rest.
  ASSERT_TRUE(std::filesystem::remove(inside + "/filler"));
  StreamOutcome resumed;
  for (int attempt = 0; attempt < 100; ++attempt) {
    resumed = Stream(stub.get(), second.token, walk);
    if (resumed.status.error_code() != grpc::StatusCode::ABORTED) break;  // old stream detaching
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(resumed.status.ok()) << "code " << resumed.status.error_code() << ": "
                                   << resumed.status.error_message();
  EXPECT_EQ(resumed.last_ack, walk.back().sequence_number());
  announced.insert(resumed.learned.begin(), resumed.learned.end());
  EXPECT_EQ(PlaceNames(stub.get()), announced);
  EXPECT_EQ(announced.size(), 8u) << "places 4..7 were not all learned after the recovery";
  EXPECT_EQ(waitpid((*server)->pid(), nullptr, WNOHANG), 0) << "the server did not stay up";
}

}  // namespace
}  // namespace topos::testing
