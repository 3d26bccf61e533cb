// Maps sharded over three real topos-servers behind Debian's nginx running
// deploy/nginx/nginx.conf (consistent hashing of the x-topos-map header the
// client library sets), all on loopback:
//  - robots streaming into several maps at once: each map's places live on
//    exactly one server, and the maps spread over the servers;
//  - a server killed mid-stream: only its maps fail (UNAVAILABLE), robots
//    on the other maps finish; restarted on its volume, its maps come back
//    with every place, and a robot that kept reconnecting resumes;
//  - ListMaps fanned out by the client library lists every map once;
//  - a map copied to another server (client::CopyMapBetweenServers), pinned
//    there in topos-pins.conf and the proxy reloaded, is served from its new
//    server with every place once the old copy is deleted;
//  - an RPC without the header is refused by the proxy.
// Skips visibly when nginx is not installed.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "client/fleet.h"
#include "client/map_move.h"
#include "client/map_routing.h"
#include "client/navigation_client.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"
#include "topos/v1/topos_service.grpc.pb.h"

extern char** environ;

namespace topos::testing {
namespace {

namespace fs = std::filesystem;
using topos::client::NavigationClient;

constexpr int kServers = 3;
const fs::path kNginxDir = fs::path(TOPOS_SOURCE_DIR) / "deploy" / "nginx";

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  close(fd);
  return ntohs(addr.sin_port);
}

bool Accepts(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = htons(port);
  const bool ok = connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  close(fd);
  return ok;
}

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Replaces the one occurrence of `from` in `text`; fails the test if there
// is not exactly one.
void ReplaceOnce(std::string* text, const std::string& from, const std::string& to) {
  const size_t at = text->find(from);
  ASSERT_NE(at, std::string::npos) << "'" << from << "' not in deploy/nginx/nginx.conf";
  ASSERT_EQ(text->find(from, at + 1), std::string::npos) << "'" << from << "' twice";
  text->replace(at, from.size(), to);
}

std::string NginxBinary() {
  for (const char* path : {"/usr/sbin/nginx", "/usr/local/sbin/nginx"}) {
    if (access(path, X_OK) == 0) return path;
  }
  return "";
}

class MapProxyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    nginx_ = NginxBinary();
    if (nginx_.empty()) GTEST_SKIP() << "nginx is not installed (apt-get install nginx)";
    if (access(ServerBinaryPath().c_str(), X_OK) != 0) GTEST_SKIP() << "topos-server not built";
    for (int i = 0; i < kServers; ++i) {
      ports_[i] = FreePort();
      StartServer(i);
      if (HasFatalFailure()) return;
    }
    StartProxy();
    if (HasFatalFailure()) return;
    PickMaps(6);
  }

  void TearDown() override {
    if (proxy_pid_ > 0) {
      kill(proxy_pid_, SIGTERM);
      waitpid(proxy_pid_, nullptr, 0);
    }
  }

  std::string Direct(int i) const { return "127.0.0.1:" + std::to_string(ports_[i]); }
  std::string Proxy() const { return "127.0.0.1:" + std::to_string(proxy_port_); }

  void StartServer(int i) {
    auto server = ServerProcess::Start(ServerBinaryPath(),
                                       (scratch_.path() / ("server-" + std::to_string(i))).string(),
                                       {"--listen", Direct(i), "--worker-threads", "2"});
    ASSERT_TRUE(server.ok()) << server.status();
    servers_[i] = std::move(*server);
  }

  // deploy/nginx/nginx.conf as it is, but for the listen port and pid file;
  // the upstreams file lists the three loopback servers.
  void StartProxy() {
    const fs::path dir = scratch_.path() / "nginx";
    fs::create_directories(dir);
    std::string conf = ReadFile(kNginxDir / "nginx.conf");
    proxy_port_ = FreePort();
    ReplaceOnce(&conf, "listen 50051 http2;",
                "listen 127.0.0.1:" + std::to_string(proxy_port_) + " http2;");
    ReplaceOnce(&conf, "pid /run/topos-proxy.pid;", "pid " + (dir / "nginx.pid").string() + ";");
    if (HasFatalFailure()) return;
    std::ofstream(dir / "nginx.conf") << conf;
    std::ostringstream upstreams;
    upstreams << "upstream topos_ring {\n  hash $http_x_topos_map consistent;\n";
    for (int i = 0; i < kServers; ++i) upstreams << "  server " << Direct(i) << " max_fails=0;\n";
    upstreams << "}\n";
    for (int i = 0; i < kServers; ++i) {
      upstreams << "upstream topos_" << i << " { server " << Direct(i) << " max_fails=0; }\n";
    }
    std::ofstream(dir / "topos-upstreams.conf") << upstreams.str();
    std::ofstream(dir / "topos-pins.conf") << ReadFile(kNginxDir / "topos-pins.conf");

    const std::string conf_path = (dir / "nginx.conf").string();
    std::vector<std::string> args = {nginx_, "-e", "stderr", "-c", conf_path, "-g", "daemon off;"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ASSERT_EQ(posix_spawn(&proxy_pid_, nginx_.c_str(), nullptr, nullptr, argv.data(), environ), 0);
    for (int i = 0; i < 200 && !Accepts(proxy_port_); ++i) {
      ASSERT_EQ(waitpid(proxy_pid_, nullptr, WNOHANG), 0) << "nginx exited (see its stderr above)";
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_TRUE(Accepts(proxy_port_)) << "nginx does not listen on " << proxy_port_;
  }

  // GetMap on `target`, with the routing header.
  grpc::Status GetMap(const std::string& target, const std::string& id, v1::Map* map) {
    auto stub = v1::Topos::NewStub(grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    client::SetMapHeader(id, &context);
    v1::GetMapRequest request;
    request.set_name("maps/" + id);
    return stub->GetMap(&context, request, map);
  }

  // The servers (indices) that hold map `id`, asked directly.
  std::vector<int> Holders(const std::string& id) {
    std::vector<int> out;
    for (int i = 0; i < kServers; ++i) {
      if (!servers_[i]) continue;
      v1::Map map;
      if (GetMap(Direct(i), id, &map).ok()) out.push_back(i);
    }
    return out;
  }

  // Chooses `count` map ids spread over every server the ring uses. Where
  // the ring puts a name depends on the servers' addresses (random ports
  // here), so fixed names could all land on one server: candidates are
  // created through the proxy, located, and taken round-robin by server;
  // the rest are deleted.
  void PickMaps(size_t count) {
    std::array<std::vector<std::string>, kServers> by_server;
    auto stub =
        v1::Topos::NewStub(grpc::CreateChannel(Proxy(), grpc::InsecureChannelCredentials()));
    for (int i = 0; i < 60; ++i) {
      const std::string id = "map-" + std::to_string(i);
      grpc::ClientContext context;
      client::SetMapHeader(id, &context);
      v1::CreateMapRequest request;
      request.set_map_id(id);
      v1::Map map;
      ASSERT_TRUE(stub->CreateMap(&context, request, &map).ok()) << id;
      const std::vector<int> holders = Holders(id);
      ASSERT_EQ(holders.size(), 1u) << id;
      by_server[holders[0]].push_back(id);
      bool enough = true;
      for (const auto& ids : by_server) enough &= ids.size() >= count / kServers;
      if (enough) break;
    }
    for (size_t round = 0; maps_.size() < count && round < count; ++round) {
      for (auto& ids : by_server) {
        if (round < ids.size() && maps_.size() < count) maps_.push_back(ids[round]);
      }
    }
    ASSERT_EQ(maps_.size(), count);
    for (int server = 0; server < kServers; ++server) {
      for (const std::string& id : by_server[server]) {
        if (std::find(maps_.begin(), maps_.end(), id) != maps_.end()) continue;
        auto direct = v1::Topos::NewStub(
            grpc::CreateChannel(Direct(server), grpc::InsecureChannelCredentials()));
        grpc::ClientContext context;
        client::SetMapHeader(id, &context);
        v1::DeleteMapRequest request;
        request.set_name("maps/" + id);
        v1::DeleteMapResponse response;
        ASSERT_TRUE(direct->DeleteMap(&context, request, &response).ok()) << id;
      }
    }
  }

  ScratchDir scratch_;
  std::vector<std::string> maps_;
  std::string nginx_;
  std::array<int, kServers> ports_{};
  std::array<std::unique_ptr<ServerProcess>, kServers> servers_;
  int proxy_port_ = 0;
  pid_t proxy_pid_ = -1;
};

// One robot's walk through map `id` via the proxy: places 0..5, 20 frames
// each, from sequence `first`. Returns the session's final status; frames
// [first, first + split) are sent before `midway` runs, the rest after it.
struct Walk {
  absl::Status status;
  int learned = 0;
  uint64_t acknowledged = 0;
};

// The worker processes of nginx's master `master` (Linux's
// /proc/PID/task/PID/children): after a reload the old workers finish their
// connections and exit; until then they may still accept new connections
// and route them by the old configuration.
std::set<std::string> NginxWorkers(pid_t master) {
  const std::string pid = std::to_string(master);
  std::ifstream in("/proc/" + pid + "/task/" + pid + "/children");
  std::set<std::string> workers;
  for (std::string worker; in >> worker;) workers.insert(worker);
  return workers;
}

Walk WalkThroughProxy(const std::string& proxy, const std::string& id, const std::string& robot,
                      uint64_t first, std::chrono::milliseconds reconnect_budget,
                      std::function<void()> midway = nullptr) {
  Walk walk;
  client::ClientOptions options;
  options.reconnect_budget = reconnect_budget;
  auto client = NavigationClient::Create(proxy, options);
  if (!client.ok()) return {client.status()};
  auto map = (*client)->GetOrCreateMap(id, v1::MapConfig());
  if (!map.ok()) return {map.status()};
  std::atomic<int> learned{0};
  auto session = (*client)->OpenSession(id, robot, [&](const v1::NavigateEvent& e) {
    if (e.has_place_learned()) ++learned;
  });
  if (!session.ok()) return {session.status()};
  const auto frames = SyntheticRun({0, 1, 2, 3, 4, 5}, 20, 6, map->descriptor_fingerprint(), first);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (i == frames.size() / 2 && midway) midway();
    walk.status = (*session)->Send(frames[i]);
    if (!walk.status.ok()) break;
  }
  if (walk.status.ok()) walk.status = (*session)->Finish();
  walk.learned = learned.load();
  walk.acknowledged = (*session)->last_acknowledged();
  return walk;
}

TEST_F(MapProxyTest, EachMapLivesOnExactlyOneServer) {
  // Six maps, eight robots at once (two maps shared by two robots).
  std::vector<std::thread> robots;
  std::vector<Walk> walks(maps_.size() + 2);
  for (size_t m = 0; m < maps_.size(); ++m) {
    robots.emplace_back([&, m] {
      walks[m] =
          WalkThroughProxy(Proxy(), maps_[m], "robot-" + maps_[m], 1, std::chrono::seconds(10));
    });
  }
  for (size_t extra = 0; extra < 2; ++extra) {
    robots.emplace_back([&, extra] {
      walks[maps_.size() + extra] = WalkThroughProxy(
          Proxy(), maps_[extra], "visitor-" + maps_[extra], 1, std::chrono::seconds(10));
    });
  }
  for (auto& r : robots) r.join();
  for (size_t w = 0; w < walks.size(); ++w) {
    ASSERT_TRUE(walks[w].status.ok()) << "walk " << w << ": " << walks[w].status;
  }

  std::map<int, int> maps_per_server;
  for (size_t m = 0; m < maps_.size(); ++m) {
    const std::vector<int> holders = Holders(maps_[m]);
    ASSERT_EQ(holders.size(), 1u) << maps_[m] << " is on " << holders.size() << " servers";
    ++maps_per_server[holders[0]];
    v1::Map direct, proxied;
    ASSERT_TRUE(GetMap(Direct(holders[0]), maps_[m], &direct).ok());
    ASSERT_TRUE(GetMap(Proxy(), maps_[m], &proxied).ok());
    EXPECT_GT(direct.place_count(), 0) << maps_[m];
    const int robots_on_map = m < 2 ? 2 : 1;
    EXPECT_EQ(direct.frame_count(), robots_on_map * 156) << maps_[m];
    EXPECT_EQ(proxied.place_count(), direct.place_count()) << "the proxy reaches the holder";
  }
  EXPECT_GE(maps_per_server.size(), 2u) << "the ring put every map on one server";

  // ListMaps fanned out to every server lists each map once; through the
  // proxy it reaches one server and lists that server's maps only.
  std::vector<std::string> direct_targets;
  for (int i = 0; i < kServers; ++i) direct_targets.push_back(Direct(i));
  auto fleet = client::ListFleetMaps(direct_targets, std::chrono::seconds(10));
  ASSERT_TRUE(fleet.ok()) << fleet.status();
  ASSERT_EQ(fleet->size(), maps_.size());
  auto through_proxy = client::ListMapsOnEach({Proxy()}, std::chrono::seconds(10));
  ASSERT_TRUE(through_proxy[0].status.ok()) << through_proxy[0].status;
  EXPECT_LT(through_proxy[0].maps.size(), maps_.size());
  bool matches_a_server = false;
  for (const auto& [server, count] : maps_per_server) {
    matches_a_server |= static_cast<int>(through_proxy[0].maps.size()) == count;
  }
  EXPECT_TRUE(matches_a_server || through_proxy[0].maps.empty());
}

TEST_F(MapProxyTest, KilledServerFailsOnlyItsMapsAndComesBackIntact) {
  for (const std::string& id : maps_) {
    ASSERT_TRUE(
        WalkThroughProxy(Proxy(), id, "robot-" + id, 1, std::chrono::seconds(10)).status.ok());
  }
  std::map<std::string, int> owner;
  std::map<std::string, int64_t> places;
  std::array<int, kServers> owned{};
  for (const std::string& id : maps_) {
    const auto holders = Holders(id);
    ASSERT_EQ(holders.size(), 1u);
    owner[id] = holders[0];
    ++owned[holders[0]];
    v1::Map map;
    ASSERT_TRUE(GetMap(Direct(owner[id]), id, &map).ok());
    places[id] = map.place_count();
  }
  const int victim = static_cast<int>(std::max_element(owned.begin(), owned.end()) - owned.begin());
  ASSERT_LT(owned[victim], static_cast<int>(maps_.size())) << "every map on one server";

  // Second walks on every map at once; halfway through, the victim dies.
  // Robots on its maps give up after their reconnect budget (2 s), but for
  // one that keeps trying (60 s) until the server is back.
  std::string patient;
  for (const std::string& id : maps_) {
    if (owner[id] == victim) patient = id;
  }
  // Robots that reached the middle of their walk (or ended before it).
  std::atomic<int> at_midway{0};
  std::atomic<bool> killed{false};
  auto midway = [&] {
    ++at_midway;
    while (!killed.load()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  };
  std::vector<Walk> walks(maps_.size() + 1);
  std::vector<std::thread> robots;
  for (size_t m = 0; m <= maps_.size(); ++m) {
    robots.emplace_back([&, m] {
      bool reached = false;
      auto mark = [&] {
        reached = true;
        midway();
      };
      walks[m] = m < maps_.size() ? WalkThroughProxy(Proxy(), maps_[m], "robot-" + maps_[m], 1000,
                                                     std::chrono::seconds(2), mark)
                                  : WalkThroughProxy(Proxy(), patient, "robot-patient", 1,
                                                     std::chrono::seconds(60), mark);
      if (!reached) ++at_midway;
    });
  }
  while (at_midway.load() < static_cast<int>(walks.size())) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const int wait_status = servers_[victim]->KillAndWait(SIGKILL);
  ASSERT_TRUE(WIFSIGNALED(wait_status));
  servers_[victim].reset();
  killed = true;

  for (size_t m = 0; m < maps_.size(); ++m) {
    robots[m].join();
    if (owner[maps_[m]] == victim) {
      EXPECT_TRUE(absl::IsUnavailable(walks[m].status)) << maps_[m] << ": " << walks[m].status;
      v1::Map map;
      EXPECT_EQ(GetMap(Proxy(), maps_[m], &map).error_code(), grpc::StatusCode::UNAVAILABLE)
          << maps_[m];
    } else {
      EXPECT_TRUE(walks[m].status.ok())
          << maps_[m] << " (not on the killed server): " << walks[m].status;
      EXPECT_EQ(walks[m].acknowledged, 1000u + 155u) << maps_[m];
    }
  }

  // Back on the same port and volume: every place of its maps is there, and
  // the patient robot's session resumes through the proxy.
  StartServer(victim);
  robots.back().join();
  EXPECT_TRUE(walks.back().status.ok()) << walks.back().status;
  EXPECT_EQ(walks.back().acknowledged, 156u);
  for (const std::string& id : maps_) {
    EXPECT_EQ(Holders(id), std::vector<int>{owner[id]}) << id;
    v1::Map map;
    ASSERT_TRUE(GetMap(Proxy(), id, &map).ok()) << id;
    EXPECT_GE(map.place_count(), places[id]) << id << " lost places";
  }
}

TEST_F(MapProxyTest, MovedMapIsServedFromItsNewServerWithEveryPlace) {
  ASSERT_TRUE(WalkThroughProxy(Proxy(), maps_[0], "robot-" + maps_[0], 1, std::chrono::seconds(10))
                  .status.ok());
  const auto holders = Holders(maps_[0]);
  ASSERT_EQ(holders.size(), 1u);
  const int from = holders[0];
  const int to = (from + 1) % kServers;
  v1::Map before;
  ASSERT_TRUE(GetMap(Direct(from), maps_[0], &before).ok());

  client::ClientOptions copy_options;
  copy_options.transfer_timeout = std::chrono::seconds(30);
  auto copy = client::CopyMapBetweenServers(maps_[0], Direct(from), Direct(to), copy_options);
  ASSERT_TRUE(copy.ok()) << copy.status();
  EXPECT_EQ(copy->place_count(), before.place_count());
  // A second copy finds the destination taken.
  EXPECT_TRUE(absl::IsAlreadyExists(
      client::CopyMapBetweenServers(maps_[0], Direct(from), Direct(to), copy_options).status()));

  // Pin, reload, then delete the source: the proxy now reaches the copy.
  std::ofstream(scratch_.path() / "nginx" / "topos-pins.conf")
      << maps_[0] << " topos_" << to << ";\n";
  const std::set<std::string> old_workers = NginxWorkers(proxy_pid_);
  ASSERT_EQ(kill(proxy_pid_, SIGHUP), 0);
  {
    auto stub =
        v1::Topos::NewStub(grpc::CreateChannel(Direct(from), grpc::InsecureChannelCredentials()));
    grpc::ClientContext context;
    client::SetMapHeader(maps_[0], &context);
    v1::DeleteMapRequest request;
    request.set_name("maps/" + maps_[0]);
    v1::DeleteMapResponse response;
    ASSERT_TRUE(stub->DeleteMap(&context, request, &response).ok());
  }
  v1::Map proxied;
  grpc::Status status;
  for (int i = 0; i < 100; ++i) {  // the reload takes effect in the new workers
    status = GetMap(Proxy(), maps_[0], &proxied);
    if (status.ok()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(status.ok()) << status.error_message();
  // A worker still on the old pin would send the walk's GetOrCreateMap to the
  // source, which recreates the map there (seen once in CI: the copy then
  // got none of the walk's frames). Go on once every old worker is gone.
  auto old_worker_left = [&] {
    for (const std::string& worker : NginxWorkers(proxy_pid_)) {
      if (old_workers.count(worker) > 0) return true;
    }
    return false;
  };
  for (int i = 0; i < 200 && old_worker_left(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_FALSE(old_worker_left()) << "nginx's old workers did not exit after the reload";
  EXPECT_EQ(proxied.place_count(), before.place_count());
  EXPECT_EQ(Holders(maps_[0]), std::vector<int>{to});

  // Robots go on through the proxy, on the new server.
  const Walk walk =
      WalkThroughProxy(Proxy(), maps_[0], "robot-" + maps_[0], 1000, std::chrono::seconds(10));
  ASSERT_TRUE(walk.status.ok()) << walk.status;
  v1::Map after;
  ASSERT_TRUE(GetMap(Direct(to), maps_[0], &after).ok());
  EXPECT_EQ(after.frame_count(), before.frame_count() + 156);
}

TEST_F(MapProxyTest, RpcWithoutTheMapHeaderIsRefusedByTheProxy) {
  ASSERT_TRUE(
      WalkThroughProxy(Proxy(), maps_[0], "robot-1", 1, std::chrono::seconds(10)).status.ok());
  auto stub = v1::Topos::NewStub(grpc::CreateChannel(Proxy(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  v1::GetMapRequest request;
  request.set_name("maps/" + maps_[0]);
  v1::Map map;
  const grpc::Status status = stub->GetMap(&context, request, &map);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_NE(status.error_message().find(client::kMapHeader), std::string::npos)
      << status.error_message();
}

}  // namespace
}  // namespace topos::testing
