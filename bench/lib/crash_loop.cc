#include "bench/lib/crash_loop.h"

#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/synchronization/mutex.h"
#include "bench/lib/rocksdb_job_watch.h"
#include "bench/lib/spawned_server.h"
#include "bench/lib/synthetic_descriptors.h"
#include "grpcpp/grpcpp.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::bench {
namespace {

using topos::v1::NavigateEvent;
using Clock = std::chrono::steady_clock;

constexpr char kSharedMap[] = "shared";
// Places per walk, frames per place, transition frames after each place.
constexpr int kPlacesPerWalk = 6;
constexpr int kFramesPerPlace = 20;
constexpr int kTransitionFrames = 6;
// Synthetic places robots choose their walks from.
constexpr int kDistinctPlaces = 10;
// A robot sends one frame every this many ms (so a kill lands mid-walk).
constexpr int kFrameIntervalMs = 4;
// The robot resends from this many frames before its last acknowledgement.
constexpr uint64_t kResendOverlap = 3;
// Map copies the admin client keeps before it deletes the oldest.
constexpr size_t kCopiesKept = 2;

std::chrono::system_clock::time_point DeadlineIn(int seconds) {
  return std::chrono::system_clock::now() + std::chrono::seconds(seconds);
}

// A status the kill explains (the server went away mid-call).
bool ServerGone(const grpc::Status& status) {
  return status.error_code() == grpc::StatusCode::UNAVAILABLE ||
         status.error_code() == grpc::StatusCode::CANCELLED ||
         status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
}

std::string Describe(const grpc::Status& status) {
  return absl::StrCat("code ", static_cast<int>(status.error_code()), ": ", status.error_message());
}

// One walk: each place's frames, then transition frames (far from all).
std::vector<v1::Frame> Walk(const std::vector<int>& places, uint64_t fingerprint, int salt) {
  std::vector<v1::Frame> frames;
  uint64_t sequence = 1;
  int transition = salt * 100000;
  for (int place : places) {
    for (int i = 0; i < kFramesPerPlace; ++i) {
      v1::Frame frame;
      frame.set_sequence_number(sequence++);
      *frame.mutable_precomputed_descriptor() =
          SyntheticDescriptor(place, static_cast<int>(sequence), fingerprint);
      frames.push_back(std::move(frame));
    }
    for (int i = 0; i < kTransitionFrames; ++i) {
      v1::Frame frame;
      frame.set_sequence_number(sequence++);
      *frame.mutable_precomputed_descriptor() = SyntheticDescriptor(-1, transition++, fingerprint);
      frames.push_back(std::move(frame));
    }
  }
  return frames;
}

// What a robot was told about a place it learned.
struct AnnouncedPlace {
  std::string robot_id;
  std::vector<uint64_t> members;
};

// Owned by its robot's thread during a round; read by Verify between rounds
// (after the join).
struct Robot {
  std::string map_id;
  std::string robot_id;
  std::vector<v1::Frame> frames;
  // The current session (empty: open a new one).
  std::string token;
  uint64_t last_ack = 0;
  uint64_t max_sent = 0;
  // Acknowledged frames of this robot's finished sessions.
  int64_t finished_acks = 0;
};

// A map copy the admin client made or removed, as last known.
struct MapCopy {
  std::string map_id;
  int64_t place_count = 0;  // the archive's
  // Known to exist (ImportMap returned, or seen after a restart) / to be
  // gone (DeleteMap returned); neither: a call was cut by a kill.
  bool exists = false;
  bool deleted = false;
};

enum class AdminOp { kNone, kExport, kImport, kDelete };

class CrashLoop {
 public:
  explicit CrashLoop(const CrashLoopOptions& options)
      : options_(options), rng_(options.seed) {
    report_.seed = options.seed;
  }

  absl::StatusOr<CrashLoopReport> Run() {
    for (int round = 0; round <= options_.kills; ++round) {
      absl::StatusOr<std::unique_ptr<SpawnedServer>> server =
          SpawnedServer::Start(options_.server_binary, options_.data_dir, options_.server_flags);
      if (!server.ok()) return server.status();
      if (round > 0) {
        absl::MutexLock lock(&mu_);
        ++report_.restarts;
      }
      const std::string target = (*server)->target();
      if (round == 0) {
        if (absl::Status set_up = SetUp(target); !set_up.ok()) return set_up;
      } else {
        Verify(target);
      }
      if (round == options_.kills) {
        server->reset();  // SIGTERM: the drain, then a last check
        CheckDataDir("after the final SIGTERM");
        break;
      }
      RunRound(round, server->get());
      CheckDataDir(absl::StrCat("after kill ", round + 1));
    }
    absl::MutexLock lock(&mu_);
    return report_;
  }

 private:
  absl::Status SetUp(const std::string& target) {
    auto stub = v1::Topos::NewStub(grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
    std::vector<std::string> maps = {kSharedMap};
    for (int i = 0; i < options_.solo_robots; ++i) maps.push_back(absl::StrCat("solo-", i));
    std::map<std::string, uint64_t> fingerprints;
    for (const std::string& id : maps) {
      grpc::ClientContext context;
      context.set_deadline(DeadlineIn(30));
      v1::CreateMapRequest request;
      request.set_map_id(id);
      // The coherency detector: its places are the walk's places (20
      // frames, one subplace), so "a learned place's first members are the
      // frames of the subplace it was learned from" holds exactly. The
      // view-change detector (the map default) tiles the transitions into
      // places whose members are more than their subplaces' frames.
      request.mutable_map()->mutable_config()->mutable_detector()->set_segmentation(
          v1::SEGMENTATION_COHERENCY);
      v1::Map map;
      const grpc::Status status = stub->CreateMap(&context, request, &map);
      if (!status.ok()) {
        return absl::UnavailableError(absl::StrCat("CreateMap ", id, ": ", Describe(status)));
      }
      fingerprints[id] = map.descriptor_fingerprint();
    }
    const int robots = options_.shared_robots + options_.solo_robots;
    for (int i = 0; i < robots; ++i) {
      auto robot = std::make_unique<Robot>();
      robot->map_id = i < options_.shared_robots
                          ? std::string(kSharedMap)
                          : absl::StrCat("solo-", i - options_.shared_robots);
      robot->robot_id = absl::StrCat("robot-", i);
      std::vector<int> places(kDistinctPlaces);
      for (int p = 0; p < kDistinctPlaces; ++p) places[p] = p;
      std::shuffle(places.begin(), places.end(), rng_);
      places.resize(kPlacesPerWalk);
      robot->frames = Walk(places, fingerprints[robot->map_id], i + 1);
      robots_.push_back(std::move(robot));
    }
    return absl::OkStatus();
  }

  void Violation(std::string what) ABSL_LOCKS_EXCLUDED(mu_) {
    absl::MutexLock lock(&mu_);
    ViolationLocked(std::move(what));
  }
  void ViolationLocked(std::string what) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    report_.violations.push_back(std::move(what));
  }

  void RunRound(int round, SpawnedServer* server) {
    const std::string target = server->target();
    std::vector<std::thread> threads;
    for (auto& robot : robots_) {
      threads.emplace_back([this, &robot, target] { RobotRound(robot.get(), target); });
    }
    std::atomic<AdminOp> op{AdminOp::kNone};
    std::mt19937_64 admin_rng(rng_());
    if (options_.admin) {
      threads.emplace_back([this, target, &op, &admin_rng] { AdminRound(target, &op, &admin_rng); });
    }
    const bool early = std::uniform_int_distribution<int>(0, 4)(rng_) == 0;
    const int delay_ms =
        early ? std::uniform_int_distribution<int>(0, options_.min_kill_delay_ms)(rng_)
              : std::uniform_int_distribution<int>(options_.min_kill_delay_ms,
                                                    options_.max_kill_delay_ms)(rng_);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    std::optional<RocksDbJobWatch> jobs;
    if (options_.kill_during_background_jobs) {
      jobs.emplace(options_.data_dir);  // this start's LOG, from its beginning
      jobs->WaitForRunningJob(std::chrono::milliseconds(options_.background_job_wait_ms));
    }
    const AdminOp in_flight = op.load();
    const int wait_status = server->KillAndWait(SIGKILL);
    if (jobs) jobs->Poll();  // all the killed process wrote: what is still running was cut
    {
      absl::MutexLock lock(&mu_);
      ++report_.kills;
      if (jobs) {
        report_.kills_in_flush += !jobs->running_flushes().empty();
        report_.kills_in_compaction += !jobs->running_compactions().empty();
        report_.kills_outside_jobs += !jobs->busy();
        report_.flushes_started += jobs->flushes_started();
        report_.compactions_started += jobs->compactions_started();
      }
      if (!WIFSIGNALED(wait_status) || WTERMSIG(wait_status) != SIGKILL) {
        ViolationLocked(absl::StrCat(
            "round ", round, ": the server had exited before the kill (status ", wait_status, ")"));
      }
      report_.kills_during_export += in_flight == AdminOp::kExport;
      report_.kills_during_import += in_flight == AdminOp::kImport;
      report_.kills_during_delete += in_flight == AdminOp::kDelete;
    }
    for (std::thread& thread : threads) thread.join();
    if (options_.log) {
      std::string line;
      {
        absl::MutexLock lock(&mu_);
        line = absl::StrCat("kill ", round + 1, " after ", delay_ms, " ms; frames sent ",
                            report_.frames_sent, ", places announced ", report_.places_announced,
                            ", violations ", report_.violations.size());
        if (jobs) {
          absl::StrAppend(&line, "; cut flushes ", jobs->running_flushes().size(),
                          ", compactions ", jobs->running_compactions().size(), " (started ",
                          jobs->flushes_started(), ", ", jobs->compactions_started(), ")");
        }
      }
      options_.log(line);
    }
  }

  // Streams sessions of `robot` until the server goes away.
  void RobotRound(Robot* robot, const std::string& target) {
    auto stub = v1::Topos::NewStub(grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
    while (RobotSession(robot, stub.get())) {
    }
  }

  // One stream of `robot`'s session; true when the walk finished (the next
  // session may start), false when the server went away.
  bool RobotSession(Robot* robot, v1::Topos::Stub* stub) {
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(120));
    auto stream = stub->Navigate(&context);
    v1::NavigateRequest open;
    open.mutable_open()->set_map(absl::StrCat("maps/", robot->map_id));
    open.mutable_open()->set_robot_id(robot->robot_id);
    const bool resuming = !robot->token.empty();
    if (resuming) {
      open.mutable_open()->set_resume_token(robot->token);
      open.mutable_open()->set_last_acknowledged_sequence_number(robot->last_ack);
    }
    NavigateEvent opened;
    if (!stream->Write(open) || !stream->Read(&opened)) {
      const grpc::Status status = stream->Finish();
      if (!ServerGone(status)) {
        Violation(absl::StrCat(robot->robot_id, ": OpenSession failed: ", Describe(status)));
      }
      return false;
    }
    if (!opened.has_session_opened()) {
      Violation(absl::StrCat(robot->robot_id, ": first event is not SessionOpened"));
      context.TryCancel();
      stream->Finish();
      return false;
    }
    const uint64_t processed = opened.session_opened().last_processed_sequence_number();
    const uint64_t sent_before = robot->max_sent;  // the reader's copy
    uint64_t resend_from = 1;
    if (resuming) {
      {
        absl::MutexLock lock(&mu_);
        ++report_.sessions_resumed;
      }
      if (!opened.session_opened().resumed()) {
        Violation(absl::StrCat(robot->robot_id, ": the resume token opened a new session"));
      }
      if (processed < robot->last_ack) {
        Violation(absl::StrCat(robot->robot_id, ": acknowledged up to ", robot->last_ack,
                               " but the restarted server had processed only ", processed));
      }
      if (processed > robot->max_sent) {
        Violation(absl::StrCat(robot->robot_id, ": the server had processed ", processed,
                               " but the robot sent only up to ", robot->max_sent));
      }
      resend_from = robot->last_ack > kResendOverlap ? robot->last_ack - kResendOverlap : 1;
    } else {
      absl::MutexLock lock(&mu_);
      ++report_.sessions_opened;
      robot->token = opened.session_opened().resume_token();
      robot->last_ack = 0;
      robot->max_sent = 0;
    }

    // The reader: every event that reaches the robot.
    std::atomic<uint64_t> last_ack{robot->last_ack};
    std::thread reader([&] {
      std::map<int, std::vector<uint64_t>> subplaces;  // of the last PlaceDetected
      NavigateEvent event;
      while (stream->Read(&event)) {
        if (event.has_frame_result()) {
          const uint64_t sequence = event.frame_result().sequence_number();
          const bool duplicate =
              event.frame_result().status() == v1::FRAME_STATUS_DUPLICATE;
          if (resuming && sequence <= processed && !duplicate) {
            Violation(absl::StrCat(robot->robot_id, ": resent frame ", sequence,
                                   " (stored position ", processed, ") was processed again"));
          } else if (sequence > processed && duplicate) {
            Violation(absl::StrCat(robot->robot_id, ": frame ", sequence,
                                   " beyond the stored position ", processed,
                                   " was called a duplicate"));
          }
          if (resuming && sequence <= sent_before) {
            absl::MutexLock lock(&mu_);
            ++report_.resent_frames_checked;
          }
        } else if (event.has_frame_error()) {
          Violation(absl::StrCat(robot->robot_id, ": frame error ",
                                 event.frame_error().message()));
        } else if (event.has_place_detected()) {
          subplaces.clear();
          for (const auto& subplace : event.place_detected().subplaces()) {
            subplaces[subplace.index()].assign(subplace.sequence_numbers().begin(),
                                               subplace.sequence_numbers().end());
          }
        } else if (event.has_place_learned() && !event.replayed()) {
          // (A replayed decision was announced before; it has no
          // PlaceDetected of its own.)
          Announce(robot, event.place_learned().place(),
                   subplaces[event.place_learned().subplace_index()]);
        } else if (event.has_acknowledgement()) {
          const uint64_t ack = event.acknowledgement().sequence_number();
          if (ack > last_ack.load()) last_ack.store(ack);
        }
      }
    });

    bool all_sent = true;
    for (const v1::Frame& frame : robot->frames) {
      if (frame.sequence_number() < resend_from) continue;
      std::this_thread::sleep_for(std::chrono::milliseconds(kFrameIntervalMs));
      v1::NavigateRequest request;
      *request.mutable_frame() = frame;
      // Before the write: a frame the server may have seen counts as sent.
      robot->max_sent = std::max(robot->max_sent, frame.sequence_number());
      if (!stream->Write(request)) {
        all_sent = false;
        break;
      }
      absl::MutexLock lock(&mu_);
      ++report_.frames_sent;
    }
    if (all_sent) stream->WritesDone();
    reader.join();
    const grpc::Status status = stream->Finish();
    robot->last_ack = std::max(robot->last_ack, last_ack.load());
    if (!status.ok()) {
      if (!ServerGone(status)) {
        Violation(absl::StrCat(robot->robot_id, ": Navigate ended with ", Describe(status)));
      }
      return false;
    }
    if (robot->last_ack != robot->frames.back().sequence_number()) {
      Violation(absl::StrCat(robot->robot_id, ": the finished walk was acknowledged only up to ",
                             robot->last_ack));
    }
    absl::MutexLock lock(&mu_);
    robot->finished_acks += static_cast<int64_t>(robot->last_ack);
    robot->token.clear();
    robot->last_ack = 0;
    robot->max_sent = 0;
    return true;
  }

  void Announce(const Robot* robot, const std::string& place,
                const std::vector<uint64_t>& members) {
    absl::MutexLock lock(&mu_);
    auto [it, added] = announced_[robot->map_id].emplace(place, AnnouncedPlace{robot->robot_id,
                                                                                members});
    if (added) {
      ++report_.places_announced;
    } else {
      report_.violations.push_back(absl::StrCat(place, " was learned twice (by ",
                                                it->second.robot_id, " and ", robot->robot_id,
                                                "): a place id was reused"));
    }
  }

  // Export the shared map, import it as a copy, delete old copies, until the
  // server goes away.
  void AdminRound(const std::string& target, std::atomic<AdminOp>* op, std::mt19937_64* rng) {
    auto stub = v1::Topos::NewStub(grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
    while (true) {
      std::this_thread::sleep_for(
          std::chrono::milliseconds(std::uniform_int_distribution<int>(20, 200)(*rng)));
      // Export.
      op->store(AdminOp::kExport);
      std::vector<v1::MapArchiveChunk> chunks;
      int64_t place_count = 0;
      {
        grpc::ClientContext context;
        context.set_deadline(DeadlineIn(60));
        v1::ExportMapRequest request;
        request.set_name(absl::StrCat("maps/", kSharedMap));
        auto reader = stub->ExportMap(&context, request);
        v1::MapArchiveChunk chunk;
        while (reader->Read(&chunk)) {
          if (chunk.has_header()) place_count = chunk.header().map().place_count();
          chunks.push_back(chunk);
        }
        const grpc::Status status = reader->Finish();
        if (!status.ok()) {
          if (!ServerGone(status)) Violation(absl::StrCat("ExportMap: ", Describe(status)));
          return;
        }
      }
      op->store(AdminOp::kNone);
      // Import as a new copy.
      op->store(AdminOp::kImport);
      MapCopy* copy = nullptr;
      {
        absl::MutexLock lock(&mu_);
        copies_.push_back(MapCopy{absl::StrCat("copy-", copies_.size()), place_count});
        copy = &copies_.back();
      }
      {
        grpc::ClientContext context;
        context.set_deadline(DeadlineIn(60));
        v1::Map imported;
        auto writer = stub->ImportMap(&context, &imported);
        v1::ImportMapRequest target_request;
        target_request.mutable_target()->set_map_id(copy->map_id);
        bool written = writer->Write(target_request);
        for (const auto& chunk : chunks) {
          if (!written) break;
          v1::ImportMapRequest request;
          *request.mutable_chunk() = chunk;
          written = writer->Write(request);
        }
        if (written) writer->WritesDone();
        const grpc::Status status = writer->Finish();
        if (!status.ok()) {
          if (!ServerGone(status)) Violation(absl::StrCat("ImportMap: ", Describe(status)));
          return;
        }
        op->store(AdminOp::kNone);
        absl::MutexLock lock(&mu_);
        copy->exists = true;
        ++report_.imports_acknowledged;
        if (imported.place_count() != place_count) {
          report_.violations.push_back(absl::StrCat(copy->map_id, " imported with ",
                                                    imported.place_count(), " places, archive ",
                                                    place_count));
        }
      }
      // Delete the oldest copy beyond the ones kept.
      MapCopy* oldest = nullptr;
      {
        absl::MutexLock lock(&mu_);
        size_t live = 0;
        for (auto it = copies_.rbegin(); it != copies_.rend(); ++it) {
          if (it->deleted || !it->exists) continue;
          if (++live > kCopiesKept) oldest = &*it;
        }
      }
      if (oldest == nullptr) continue;
      op->store(AdminOp::kDelete);
      grpc::ClientContext context;
      context.set_deadline(DeadlineIn(60));
      v1::DeleteMapRequest request;
      request.set_name(absl::StrCat("maps/", oldest->map_id));
      v1::DeleteMapResponse response;
      const grpc::Status status = stub->DeleteMap(&context, request, &response);
      op->store(AdminOp::kNone);
      if (!status.ok()) {
        if (!ServerGone(status)) Violation(absl::StrCat("DeleteMap: ", Describe(status)));
        // Unknown after the kill: Verify finds out.
        absl::MutexLock lock(&mu_);
        oldest->exists = false;
        return;
      }
      absl::MutexLock lock(&mu_);
      oldest->deleted = true;
      oldest->exists = false;
      ++report_.deletes_acknowledged;
    }
  }

  // The map resource, or nullopt when NOT_FOUND (a violation otherwise).
  std::optional<v1::Map> GetMap(v1::Topos::Stub* stub, const std::string& map_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(30));
    v1::GetMapRequest request;
    request.set_name(absl::StrCat("maps/", map_id));
    v1::Map map;
    const grpc::Status status = stub->GetMap(&context, request, &map);
    if (status.error_code() == grpc::StatusCode::NOT_FOUND) return std::nullopt;
    if (!status.ok()) {
      ViolationLocked(absl::StrCat("GetMap ", map_id, " after a restart: ", Describe(status)));
      return std::nullopt;
    }
    return map;
  }

  // Every place of `map_id`: name -> member sequence numbers.
  std::map<std::string, std::vector<uint64_t>> ListPlaces(v1::Topos::Stub* stub,
                                                          const std::string& map_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    std::map<std::string, std::vector<uint64_t>> places;
    std::string token;
    do {
      grpc::ClientContext context;
      context.set_deadline(DeadlineIn(30));
      v1::ListPlacesRequest request;
      request.set_parent(absl::StrCat("maps/", map_id));
      request.set_page_size(50);
      request.set_page_token(token);
      request.set_view(v1::PLACE_VIEW_FULL);
      v1::ListPlacesResponse response;
      const grpc::Status status = stub->ListPlaces(&context, request, &response);
      if (!status.ok()) {
        ViolationLocked(
            absl::StrCat("ListPlaces ", map_id, " after a restart: ", Describe(status)));
        break;
      }
      for (const auto& place : response.places()) {
        auto& members = places[place.name()];
        for (const auto& member : place.members()) members.push_back(member.sequence_number());
      }
      token = response.next_page_token();
    } while (!token.empty());
    return places;
  }

  // The checks after a restart, before any robot resumes. No other thread
  // runs then; the lock is held throughout for the annotations' sake.
  void Verify(const std::string& target) ABSL_LOCKS_EXCLUDED(mu_) {
    auto stub = v1::Topos::NewStub(grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
    absl::MutexLock lock(&mu_);
    std::map<std::string, int64_t> acked;
    report_.frames_acknowledged = 0;
    for (const auto& robot : robots_) {
      const int64_t frames = robot->finished_acks + static_cast<int64_t>(robot->last_ack);
      acked[robot->map_id] += frames;
      report_.frames_acknowledged += frames;
    }
    for (const auto& [map_id, acked_frames] : acked) {
      const std::optional<v1::Map> map = GetMap(stub.get(), map_id);
      if (!map.has_value()) {
        ViolationLocked(absl::StrCat("map ", map_id, " is gone after a restart"));
        continue;
      }
      int64_t& seen = frame_counts_[map_id];
      if (map->frame_count() < seen) {
        ViolationLocked(absl::StrCat(map_id, ": frame_count went down from ", seen, " to ",
                                     map->frame_count()));
      }
      if (map->frame_count() < acked_frames) {
        ViolationLocked(absl::StrCat(map_id, ": frame_count ", map->frame_count(), " is below the ",
                                     acked_frames, " acknowledged frames"));
      }
      seen = std::max(seen, map->frame_count());
      const auto places = ListPlaces(stub.get(), map_id);
      for (const auto& [name, announced] : announced_[map_id]) {
        ++report_.place_checks;
        const auto it = places.find(name);
        if (it == places.end()) {
          ViolationLocked(absl::StrCat(name, ", announced to ", announced.robot_id, ", is gone"));
          continue;
        }
        const std::vector<uint64_t>& members = it->second;
        if (members.size() < announced.members.size() ||
            !std::equal(announced.members.begin(), announced.members.end(), members.begin())) {
          ViolationLocked(absl::StrCat(name, " has members [", absl::StrJoin(members, ","),
                                       "], announced with [", absl::StrJoin(announced.members, ","),
                                       "]"));
        }
      }
    }
    for (MapCopy& copy : copies_) {
      const std::optional<v1::Map> map = GetMap(stub.get(), copy.map_id);
      if (copy.deleted) {
        if (map.has_value()) ViolationLocked(absl::StrCat(copy.map_id, " was deleted but is back"));
        continue;
      }
      if (!map.has_value()) {
        if (copy.exists) ViolationLocked(absl::StrCat(copy.map_id, " was imported but is gone"));
        copy.deleted = true;  // a cut import or delete that did not happen / did
        continue;
      }
      if (map->place_count() != copy.place_count) {
        ViolationLocked(absl::StrCat(copy.map_id, " has ", map->place_count(),
                                     " places, its archive had ", copy.place_count));
      }
      copy.exists = true;
    }
  }

  // Runs `topos-server --check-data-dir` on the (stopped) server's directory.
  void CheckDataDir(const std::string& when) {
    if (!options_.check_data_dir) return;
    std::string output;
    const int wait_status = RunAndCapture(
        {options_.server_binary, "--check-data-dir", options_.data_dir}, &output);
    {
      absl::MutexLock lock(&mu_);
      ++report_.data_dir_checks;
    }
    if (!WIFEXITED(wait_status) || WEXITSTATUS(wait_status) != 0) {
      Violation(absl::StrCat("--check-data-dir ", when, " failed: ", output));
    }
  }

  const CrashLoopOptions options_;
  std::mt19937_64 rng_;
  std::vector<std::unique_ptr<Robot>> robots_;

  absl::Mutex mu_;
  CrashLoopReport report_ ABSL_GUARDED_BY(mu_);
  // Per map: every place a robot was told it learned.
  std::map<std::string, std::map<std::string, AnnouncedPlace>> announced_ ABSL_GUARDED_BY(mu_);
  // Per map: the highest frame_count seen after a restart (Verify only).
  std::map<std::string, int64_t> frame_counts_ ABSL_GUARDED_BY(mu_);
  // A deque: pointers stay valid on push_back.
  std::deque<MapCopy> copies_ ABSL_GUARDED_BY(mu_);
};

}  // namespace

absl::StatusOr<CrashLoopReport> RunCrashLoop(const CrashLoopOptions& options) {
  CrashLoop loop(options);
  return loop.Run();
}

}  // namespace topos::bench
