#include "bench/lib/soak.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "bench/lib/load_generator.h"
#include "bench/lib/stalled_readers.h"
#include "grpcpp/grpcpp.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::bench {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::chrono::system_clock::time_point DeadlineIn(double seconds) {
  return std::chrono::system_clock::now() +
         std::chrono::milliseconds(static_cast<int64_t>(seconds * 1000.0));
}

// Reads the server's RSS every `period_s` until `stop` is notified.
void SampleRss(pid_t pid, double period_s, Clock::time_point start, absl::Notification* stop,
               std::vector<RssSample>* samples) {
  do {
    absl::StatusOr<ProcessUsage> usage = ReadProcessUsage(pid);
    if (usage.ok()) samples->push_back(RssSample{SecondsSince(start), usage->rss_kb});
  } while (!stop->WaitForNotificationWithTimeout(absl::Seconds(period_s)));
}

enum class IdleOutcome { kResumed, kOpened, kFailed };

// One idle robot's cycle: a new connection, OpenSession resuming `*token`
// (a fresh session when it is empty), then nothing until `until`, then a
// cancel. A resume right after the previous cycle's cancel can meet the
// session still attached (ABORTED): it is retried.
IdleOutcome IdleCycle(const std::string& target, const std::string& map, const std::string& robot,
                      Clock::time_point until, std::string* token, std::string* failure) {
  grpc::ChannelArguments args;
  args.SetInt("grpc.use_local_subchannel_pool", 1);
  auto stub = topos::v1::Topos::NewStub(
      grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args));
  for (int attempt = 0; attempt < 100; ++attempt) {
    grpc::ClientContext context;
    context.set_deadline(
        DeadlineIn(std::chrono::duration<double>(until - Clock::now()).count() + 30.0));
    auto stream = stub->Navigate(&context);
    topos::v1::NavigateRequest open;
    open.mutable_open()->set_map(map);
    open.mutable_open()->set_robot_id(robot);
    open.mutable_open()->set_resume_token(*token);
    topos::v1::NavigateEvent event;
    if (stream->Write(open) && stream->Read(&event) && event.has_session_opened()) {
      const bool resumed = event.session_opened().resumed();
      *token = event.session_opened().resume_token();
      while (Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      context.TryCancel();
      stream->Finish();
      return resumed ? IdleOutcome::kResumed : IdleOutcome::kOpened;
    }
    const grpc::Status status = stream->Finish();
    if (status.error_code() != grpc::StatusCode::ABORTED) {
      *failure =
          absl::StrCat("idle ", robot, ": ", status.error_code(), " ", status.error_message());
      token->clear();  // the next cycle opens a fresh session
      return IdleOutcome::kFailed;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  *failure = absl::StrCat("idle ", robot, ": the session stayed attached");
  return IdleOutcome::kFailed;
}

// DeleteMap, retried while a cancelled stream still holds the map.
bool DeleteMap(topos::v1::Topos::Stub* stub, const std::string& name) {
  for (int attempt = 0; attempt < 50; ++attempt) {
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(30.0));
    topos::v1::DeleteMapRequest request;
    request.set_name(name);
    topos::v1::DeleteMapResponse response;
    const grpc::Status status = stub->DeleteMap(&context, request, &response);
    if (status.ok() || status.error_code() == grpc::StatusCode::NOT_FOUND) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

}  // namespace

absl::Status SoakOptions::Validate() const {
  if (!absl::StartsWith(target, "127.0.0.1:") && !absl::StartsWith(target, "localhost:")) {
    return absl::InvalidArgumentError(
        absl::StrCat("target '", target, "' is not on 127.0.0.1 (loopback only)"));
  }
  if (server_pid <= 0) return absl::InvalidArgumentError("server_pid is not set");
  if (!(cycle_s >= 2.0) || cycle_s > 600.0) {
    return absl::InvalidArgumentError(absl::StrCat("cycle_s is ", cycle_s, "; [2, 600] allowed"));
  }
  if (!(seconds >= cycle_s) || seconds > 24 * 3600.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("seconds is ", seconds, "; [cycle_s, 86400] allowed"));
  }
  if (robots < 1 || robots > 256 || stalled_readers < 0 || stalled_readers > 256 ||
      idle_robots < 0 || idle_robots > 256) {
    return absl::InvalidArgumentError("robots is 1..256, stalled_readers and idle_robots 0..256");
  }
  if (!(fps > 0.0) || fps > 100.0) {
    return absl::InvalidArgumentError(absl::StrCat("fps is ", fps, "; (0, 100] allowed"));
  }
  if (!(stall_hold_s > 0.0) || stall_hold_s >= cycle_s) {
    return absl::InvalidArgumentError(
        absl::StrCat("stall_hold_s is ", stall_hold_s, "; (0, cycle_s) allowed"));
  }
  if (!(sample_s > 0.0) || !(warmup_s >= 0.0) || warmup_s >= seconds) {
    return absl::InvalidArgumentError("sample_s must be > 0 and warmup_s in [0, seconds)");
  }
  if (!(max_growth_mib > 0.0)) return absl::InvalidArgumentError("max_growth_mib must be > 0");
  return absl::OkStatus();
}

double RssSlopeKbPerSecond(const std::vector<RssSample>& samples, double from_s) {
  double n = 0, sum_t = 0, sum_r = 0, sum_tt = 0, sum_tr = 0;
  for (const RssSample& s : samples) {
    if (s.t_s < from_s) continue;
    const double r = static_cast<double>(s.rss_kb);
    n += 1;
    sum_t += s.t_s;
    sum_r += r;
    sum_tt += s.t_s * s.t_s;
    sum_tr += s.t_s * r;
  }
  const double denominator = n * sum_tt - sum_t * sum_t;
  if (n < 2 || denominator <= 0) return 0.0;
  return (n * sum_tr - sum_t * sum_r) / denominator;
}

int64_t PeakGrowthKb(const std::vector<RssSample>& samples, double from_s) {
  std::vector<RssSample> measured;
  for (const RssSample& s : samples) {
    if (s.t_s >= from_s) measured.push_back(s);
  }
  if (measured.size() < 3) return 0;
  const double start = measured.front().t_s;
  const double third = (measured.back().t_s - start) / 3.0;
  int64_t first_peak = 0, last_peak = 0;
  for (const RssSample& s : measured) {
    if (s.t_s <= start + third) first_peak = std::max(first_peak, s.rss_kb);
    if (s.t_s >= start + 2.0 * third) last_peak = std::max(last_peak, s.rss_kb);
  }
  return last_peak - first_peak;
}

absl::StatusOr<SoakResult> RunSoak(const SoakOptions& options,
                                   const std::vector<std::string>& jpegs) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (jpegs.empty()) return absl::InvalidArgumentError("jpegs is empty");
  auto admin = topos::v1::Topos::NewStub(
      grpc::CreateChannel(options.target, grpc::InsecureChannelCredentials()));
  std::vector<std::string> idle_maps;
  for (int i = 0; i < options.idle_robots; ++i) {
    absl::StatusOr<topos::v1::Map> map = CreateBenchMap(admin.get(), absl::StrCat("soak-idle-", i));
    if (!map.ok()) return map.status();
    idle_maps.push_back(map->name());
  }
  std::vector<std::string> idle_tokens(options.idle_robots);

  SoakResult result;
  const Clock::time_point start = Clock::now();
  absl::Notification stop_sampling;
  std::thread sampler(SampleRss, options.server_pid, options.sample_s, start, &stop_sampling,
                      &result.samples);
  absl::Mutex mutex;  // guards result's counters and first_failure below
  auto note_failure = [&](const std::string& failure) {
    absl::MutexLock lock(&mutex);
    if (result.first_failure.empty()) result.first_failure = failure;
  };

  for (int cycle = 0; cycle == 0 || SecondsSince(start) + options.cycle_s <= options.seconds;
       ++cycle) {
    const Clock::time_point cycle_end =
        Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(options.cycle_s * 1000.0));
    LoadOptions load;
    load.target = options.target;
    load.streams = options.robots;
    load.fps = options.fps;
    // Leave a second for the last frames' results before the next cycle.
    load.duration_s = std::max(1.0, options.cycle_s - 1.0);
    load.frames_per_stream = static_cast<int>(load.duration_s * options.fps) + 1;
    load.map_prefix = absl::StrCat("soak-c", cycle);

    std::vector<std::thread> threads;
    if (options.stalled_readers > 0) {
      threads.emplace_back([&] {
        StallOptions stall;
        stall.target = options.target;
        stall.streams = options.stalled_readers;
        stall.frame_bytes = options.stall_frame_bytes;
        stall.hold_s = options.stall_hold_s;
        stall.map_prefix = absl::StrCat("soak-stall-c", cycle);
        absl::StatusOr<StallResult> stalled = RunStalledReaders(stall, [] {});
        absl::MutexLock lock(&mutex);
        if (!stalled.ok()) {
          if (result.first_failure.empty()) result.first_failure = stalled.status().ToString();
          return;
        }
        result.stalled_opened += stalled->streams_opened;
        result.stalled_ended_early += stalled->ended_early;
      });
    }
    for (int i = 0; i < options.idle_robots; ++i) {
      threads.emplace_back([&, i] {
        std::string failure;
        const IdleOutcome outcome =
            IdleCycle(options.target, idle_maps[i], absl::StrCat("soak-idle-robot-", i), cycle_end,
                      &idle_tokens[i], &failure);
        absl::MutexLock lock(&mutex);
        if (outcome == IdleOutcome::kResumed) ++result.idle_resumed;
        if (outcome == IdleOutcome::kFailed) {
          ++result.idle_failed;
          if (result.first_failure.empty()) result.first_failure = failure;
        }
      });
    }
    absl::StatusOr<LoadResult> robots = RunLoad(load, jpegs);
    for (std::thread& t : threads) t.join();
    if (!robots.ok()) {
      note_failure(robots.status().ToString());
    } else {
      result.frames_sent += robots->frames_sent;
      result.frame_results += robots->frame_results;
      result.frame_errors += robots->frame_errors;
      result.failed_streams += robots->failed_streams;
      if (robots->failed_streams > 0) note_failure(robots->first_failure);
    }
    for (int i = 0; i < options.robots; ++i) {
      if (!DeleteMap(admin.get(), absl::StrCat("maps/", load.map_prefix, "-", i))) {
        ++result.maps_not_deleted;
      }
    }
    for (int i = 0; i < options.stalled_readers; ++i) {
      if (!DeleteMap(admin.get(), absl::StrCat("maps/soak-stall-c", cycle, "-", i))) {
        ++result.maps_not_deleted;
      }
    }
    ++result.cycles;
  }
  stop_sampling.Notify();
  sampler.join();
  for (const std::string& name : idle_maps) DeleteMap(admin.get(), name);

  result.slope_mib_per_min = RssSlopeKbPerSecond(result.samples, options.warmup_s) * 60.0 / 1024.0;
  result.peak_growth_mib = PeakGrowthKb(result.samples, options.warmup_s) / 1024.0;
  int measured = 0;
  for (const RssSample& s : result.samples) measured += s.t_s >= options.warmup_s ? 1 : 0;
  result.held = measured >= 6 && result.peak_growth_mib <= options.max_growth_mib;
  return result;
}

}  // namespace topos::bench
