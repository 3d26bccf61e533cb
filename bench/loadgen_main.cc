// topos-loadgen: server throughput under N concurrent robot streams.
//
//   topos-loadgen (--server 127.0.0.1:PORT [--server-pid PID] |
//                  --spawn-server PATH --data-dir DIR)
//                 [--streams 1,8,32] [--shared-map] [--frames-per-stream 200]
//                 [--duration 30] [--worker-threads N] [--width 640 --height 480]
//                 [--gardens-point DIR] [--robots 64 --fps 10]
//
// Saturated (default): for each stream count, N Navigate streams of 640x480
// JPEGs sent as fast as the server accepts them (gRPC flow control), then
// the in-process pipeline (decode + BubbleDescriptor + PlaceDetector) on
// --worker-threads threads over as many frames. Prints a Markdown table:
// frames/s, latency from send to FrameResult (p50/p99), server CPU over the
// run (utime+stime from /proc/<pid>/stat) and peak RSS (VmHWM), and gRPC /
// in-process throughput.
//
// Paced (--fps F > 0; --robots is --streams by another name): each robot
// sends F frames/s, spread over the frame period, and latency runs from a
// frame's due time to its FrameResult (bench/lib/load_generator.h). The
// table gives p50/p99/max latency, late frames, and server CPU per frame.
// Loopback only; every run is bounded by --frames-per-stream and --duration.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "base/allocator_tuning.h"
#include "bench/lib/load_generator.h"
#include "bench/lib/spawned_server.h"

namespace {

constexpr char kUsage[] =
    "usage: topos-loadgen (--server 127.0.0.1:PORT [--server-pid PID] |\n"
    "                      --spawn-server PATH --data-dir DIR)\n"
    "                     [--streams 1,8,32] [--shared-map] [--frames-per-stream 200]\n"
    "                     [--duration 30] [--worker-threads N] [--width 640 --height 480]\n"
    "                     [--gardens-point DIR] [--robots 64 --fps 10]\n";

struct Flags {
  std::string server;
  int server_pid = 0;
  std::string spawn_server;
  std::string data_dir;
  std::vector<int> streams = {1, 8, 32};
  bool shared_map = false;
  int frames_per_stream = 200;
  double duration_s = 30.0;
  int worker_threads = 0;  // 0: hardware concurrency, as the server
  int width = 640;
  int height = 480;
  double fps = 0.0;  // > 0: paced mode
  std::string gardens_point = TOPOS_DATA_DIR "/GardensPointWalking";
};

absl::Status ParseFlags(int argc, char** argv, Flags* flags) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") return absl::CancelledError("help");
    if (flag == "--shared-map") {
      flags->shared_map = true;
      continue;
    }
    if (i + 1 >= argc) return absl::InvalidArgumentError(absl::StrCat(flag, " needs a value"));
    const std::string value = argv[++i];
    auto bad = [&] {
      return absl::InvalidArgumentError(absl::StrCat("bad value for ", flag, ": '", value, "'"));
    };
    if (flag == "--server") {
      flags->server = value;
    } else if (flag == "--server-pid") {
      if (!absl::SimpleAtoi(value, &flags->server_pid)) return bad();
    } else if (flag == "--spawn-server") {
      flags->spawn_server = value;
    } else if (flag == "--data-dir") {
      flags->data_dir = value;
    } else if (flag == "--fps") {
      if (!absl::SimpleAtod(value, &flags->fps) || !(flags->fps > 0.0) || flags->fps > 1000.0) {
        return bad();
      }
    } else if (flag == "--streams" || flag == "--robots") {
      flags->streams.clear();
      for (absl::string_view part : absl::StrSplit(value, ',')) {
        int n = 0;
        if (!absl::SimpleAtoi(part, &n) || n < 1 || n > 256) return bad();
        flags->streams.push_back(n);
      }
    } else if (flag == "--frames-per-stream") {
      if (!absl::SimpleAtoi(value, &flags->frames_per_stream)) return bad();
    } else if (flag == "--duration") {
      if (!absl::SimpleAtod(value, &flags->duration_s)) return bad();
    } else if (flag == "--worker-threads") {
      if (!absl::SimpleAtoi(value, &flags->worker_threads) || flags->worker_threads < 0) {
        return bad();
      }
    } else if (flag == "--width") {
      if (!absl::SimpleAtoi(value, &flags->width)) return bad();
    } else if (flag == "--height") {
      if (!absl::SimpleAtoi(value, &flags->height)) return bad();
    } else if (flag == "--gardens-point") {
      flags->gardens_point = value;
    } else {
      return absl::InvalidArgumentError(absl::StrCat("unknown flag ", flag));
    }
  }
  if (flags->server.empty() == flags->spawn_server.empty()) {
    return absl::InvalidArgumentError("exactly one of --server and --spawn-server is required");
  }
  if (!flags->server.empty() && !absl::StartsWith(flags->server, "127.0.0.1:") &&
      !absl::StartsWith(flags->server, "localhost:")) {
    return absl::InvalidArgumentError(
        absl::StrCat("--server ", flags->server, " is not on 127.0.0.1 (loopback only)"));
  }
  if (!flags->spawn_server.empty() && flags->data_dir.empty()) {
    return absl::InvalidArgumentError("--spawn-server needs --data-dir");
  }
  if (flags->worker_threads == 0) {
    flags->worker_threads = std::max(1u, std::thread::hardware_concurrency());
  }
  return absl::OkStatus();
}

std::string Format(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

int Run(const Flags& flags) {
  std::string source;
  absl::StatusOr<std::vector<std::string>> jpegs =
      topos::bench::LoadFrames(flags.gardens_point, 200, flags.width, flags.height, &source);
  if (!jpegs.ok()) {
    std::fprintf(stderr, "topos-loadgen: frames: %s\n",
                 std::string(jpegs.status().message()).c_str());
    return 1;
  }

  std::unique_ptr<topos::bench::SpawnedServer> spawned;
  std::string target = flags.server;
  int pid = flags.server_pid;
  if (!flags.spawn_server.empty()) {
    absl::StatusOr<std::unique_ptr<topos::bench::SpawnedServer>> started =
        topos::bench::SpawnedServer::Start(
            flags.spawn_server, flags.data_dir,
            {"--worker-threads", std::to_string(flags.worker_threads)});
    if (!started.ok()) {
      std::fprintf(stderr, "topos-loadgen: %s\n", std::string(started.status().message()).c_str());
      return 1;
    }
    spawned = *std::move(started);
    target = spawned->target();
    pid = spawned->pid();
  }

  const bool paced = flags.fps > 0.0;
  std::printf("frames: %s; server %s (pid %s), %d worker threads, %s, %s\n\n", source.c_str(),
              target.c_str(), pid > 0 ? std::to_string(pid).c_str() : "unknown",
              flags.worker_threads,
              flags.shared_map ? "one map shared by all streams" : "one map per stream",
              paced ? absl::StrCat("paced at ", Format(flags.fps, 1), " frames/s per robot").c_str()
                    : "saturated (as fast as the server accepts)");
  if (paced) {
    std::printf(
        "| robots | fps each | offered frames/s | frames | achieved frames/s | p50 ms | p99 ms | "
        "max ms | late frames | server CPU s | server CPU %% | server CPU ms/frame | "
        "server peak RSS MiB |\n"
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  } else {
    std::printf(
        "| streams | frames | gRPC frames/s | p50 ms | p99 ms | server CPU s | server CPU %% | "
        "server peak RSS MiB | in-process frames/s | gRPC / in-process |\n"
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  }
  std::fflush(stdout);

  int exit_code = 0;
  const std::string run_tag =
      absl::StrCat("load", ::getpid(), "-",
                   std::chrono::system_clock::now().time_since_epoch() / std::chrono::seconds(1));
  for (int streams : flags.streams) {
    topos::bench::LoadOptions options;
    options.target = target;
    options.streams = streams;
    options.shared_map = flags.shared_map;
    options.frames_per_stream = flags.frames_per_stream;
    options.duration_s = flags.duration_s;
    options.fps = flags.fps;
    options.map_prefix = absl::StrCat(run_tag, "-s", streams);

    absl::StatusOr<topos::bench::ProcessUsage> before =
        pid > 0 ? topos::bench::ReadProcessUsage(pid)
                : absl::StatusOr<topos::bench::ProcessUsage>(absl::NotFoundError("no pid"));
    absl::StatusOr<topos::bench::LoadResult> load = topos::bench::RunLoad(options, *jpegs);
    if (!load.ok()) {
      std::fprintf(stderr, "topos-loadgen: %d streams: %s\n", streams,
                   std::string(load.status().message()).c_str());
      return 1;
    }
    absl::StatusOr<topos::bench::ProcessUsage> after =
        pid > 0 ? topos::bench::ReadProcessUsage(pid)
                : absl::StatusOr<topos::bench::ProcessUsage>(absl::NotFoundError("no pid"));
    std::string cpu_s = "n/a", cpu_pct = "n/a", cpu_per_frame = "n/a", rss = "n/a";
    if (before.ok() && after.ok()) {
      const double cpu = after->cpu_s - before->cpu_s;
      cpu_s = Format(cpu, 1);
      cpu_pct = Format(100.0 * cpu / load->wall_s, 0);
      if (load->frame_results > 0) cpu_per_frame = Format(1000.0 * cpu / load->frame_results, 2);
      rss = Format(after->peak_rss_kb / 1024.0, 0);
    }

    if (paced) {
      std::printf("| %d | %s | %s | %lld | %s | %s | %s | %s | %lld | %s | %s | %s | %s |\n",
                  streams, Format(flags.fps, 1).c_str(), Format(streams * flags.fps, 0).c_str(),
                  static_cast<long long>(load->frame_results),
                  Format(load->frames_per_s, 1).c_str(), Format(load->latency_p50_ms, 1).c_str(),
                  Format(load->latency_p99_ms, 1).c_str(), Format(load->latency_max_ms, 1).c_str(),
                  static_cast<long long>(load->late_frames), cpu_s.c_str(), cpu_pct.c_str(),
                  cpu_per_frame.c_str(), rss.c_str());
    } else {
      absl::StatusOr<topos::bench::PipelineResult> pipeline = topos::bench::RunInProcessPipeline(
          *jpegs, flags.worker_threads, streams, flags.frames_per_stream, flags.duration_s);
      if (!pipeline.ok()) {
        std::fprintf(stderr, "topos-loadgen: in-process pipeline: %s\n",
                     std::string(pipeline.status().message()).c_str());
        return 1;
      }
      std::printf(
          "| %d | %lld | %s | %s | %s | %s | %s | %s | %s | %s |\n", streams,
          static_cast<long long>(load->frame_results), Format(load->frames_per_s, 1).c_str(),
          Format(load->latency_p50_ms, 1).c_str(), Format(load->latency_p99_ms, 1).c_str(),
          cpu_s.c_str(), cpu_pct.c_str(), rss.c_str(), Format(pipeline->frames_per_s, 1).c_str(),
          pipeline->frames_per_s > 0
              ? (Format(100.0 * load->frames_per_s / pipeline->frames_per_s, 0) + " %").c_str()
              : "n/a");
    }
    std::fflush(stdout);
    if (load->frame_results != load->frames_sent || load->frame_errors > 0 ||
        load->failed_streams > 0) {
      std::fprintf(stderr,
                   "topos-loadgen: %d streams: %lld sent, %lld results, %lld frame errors, "
                   "%d failed streams%s%s\n",
                   streams, static_cast<long long>(load->frames_sent),
                   static_cast<long long>(load->frame_results),
                   static_cast<long long>(load->frame_errors), load->failed_streams,
                   load->failed_streams > 0 ? ": " : "", load->first_failure.c_str());
      exit_code = 1;
    }
  }
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  // As topos-server does, so the in-process pipeline pays the same
  // allocation costs as the server's workers.
  topos::TuneAllocatorForFrames();
  Flags flags;
  if (absl::Status s = ParseFlags(argc, argv, &flags); !s.ok()) {
    if (absl::IsCancelled(s)) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fprintf(stderr, "topos-loadgen: %s\n%s", std::string(s.message()).c_str(), kUsage);
    return 2;
  }
  return Run(flags);
}
