// topos-loadgen: server throughput under N concurrent robot streams.
//
//   topos-loadgen (--server 127.0.0.1:PORT [--server-pid PID] |
//                  --spawn-server PATH --data-dir DIR)
//                 [--streams 1,8,32] [--shared-map] [--frames-per-stream 200]
//                 [--duration 30] [--worker-threads N] [--width 640 --height 480]
//                 [--gardens-point DIR] [--robots 64 --fps 10]
//                 [--tls-ca CA.pem [--tls-cert C.pem --tls-key K.pem]] [--token-file F]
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
//
// A secured --server takes the client options of topos-client (TLS, mutual
// TLS, a bearer token; client/channel_security.h) with the same environment
// variables (TOPOS_TLS_CA, TOPOS_TOKEN); the token needs the admin role
// (the run creates its maps). Arguments are parsed with CLI11; --help lists
// them; a usage error exits with 2, a failed run with 1.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "base/allocator_tuning.h"
#include "bench/lib/load_generator.h"
#include "bench/lib/spawned_server.h"
#include "client/channel_security.h"

namespace {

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
  topos::client::ChannelSecurity security;  // --server only
};

// Parses argv into `flags`. Returns -1 to go on, or the exit code (0 after
// --help, 2 after a usage error, both printed).
int ParseFlags(int argc, char** argv, Flags* flags) {
  CLI::App app{
      "topos-loadgen: server throughput and latency under N concurrent robot streams "
      "(bench/lib/load_generator.h)."};
  app.name("topos-loadgen");
  app.get_formatter()->column_width(34);
  CLI::Option* server = app.add_option("--server", flags->server,
                                       "a running server, 127.0.0.1:PORT or localhost:PORT");
  app.add_option("--server-pid", flags->server_pid,
                 "its pid, for the CPU and peak RSS columns (default: not shown)")
      ->needs(server)
      ->check(CLI::PositiveNumber);
  CLI::Option* spawn =
      app.add_option("--spawn-server", flags->spawn_server,
                     "start this topos-server binary (plaintext, loopback) for the run")
          ->check(CLI::ExistingFile)
          ->excludes(server);
  app.add_option("--data-dir", flags->data_dir, "the spawned server's data directory")
      ->needs(spawn);
  auto streams_help = "stream counts N[,N...], each 1..256 (default 1,8,32)";
  CLI::Option* streams = app.add_option("--streams", flags->streams, streams_help)
                             ->delimiter(',')
                             ->check(CLI::Range(1, 256));
  app.add_option("--robots", flags->streams, "--streams by another name (paced runs)")
      ->delimiter(',')
      ->check(CLI::Range(1, 256))
      ->excludes(streams);
  app.add_flag("--shared-map", flags->shared_map, "every stream navigates one map");
  app.add_option("--frames-per-stream", flags->frames_per_stream,
                 "frames each stream sends at most (default 200)")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--duration", flags->duration_s,
                 "seconds each stream count runs at most (default 30)")
      ->check(CLI::Range(0.001, 3600.0));
  app.add_option("--worker-threads", flags->worker_threads,
                 "in-process pipeline and spawned server threads (default: cores)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--width", flags->width, "frame width in pixels (default 640)")
      ->check(CLI::Range(16, 8192));
  app.add_option("--height", flags->height, "frame height in pixels (default 480)")
      ->check(CLI::Range(16, 8192));
  app.add_option("--fps", flags->fps, "paced: frames/s per robot, (0, 1000] (default: saturated)")
      ->check(CLI::Range(0.001, 1000.0));
  app.add_option("--gardens-point", flags->gardens_point,
                 "GardensPointWalking folder for real frames (synthetic frames without it)");
  app.add_option("--tls-ca", flags->security.tls_ca,
                 "PEM CA that signed the server's certificate: talk TLS (default: plaintext)")
      ->envname("TOPOS_TLS_CA")
      ->check(CLI::ExistingFile)
      ->excludes(spawn);
  app.add_option("--tls-cert", flags->security.tls_cert,
                 "PEM client certificate, for servers that ask for one (mutual TLS)")
      ->check(CLI::ExistingFile)
      ->excludes(spawn);
  app.add_option("--tls-key", flags->security.tls_key, "PEM key of --tls-cert")
      ->check(CLI::ExistingFile)
      ->excludes(spawn);
  app.add_option("--token-file", flags->security.token_file,
                 "file whose first line is the bearer token (else $TOPOS_TOKEN); admin role")
      ->check(CLI::ExistingFile)
      ->excludes(spawn);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::fputs(app.help().c_str(), stdout);
    return 0;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "topos-loadgen: %s\nRun with --help for the options.\n", e.what());
    return 2;
  }
  auto usage_error = [](const std::string& message) {
    std::fprintf(stderr, "topos-loadgen: %s\nRun with --help for the options.\n", message.c_str());
    return 2;
  };
  if (flags->server.empty() == flags->spawn_server.empty()) {
    return usage_error("exactly one of --server and --spawn-server is required");
  }
  if (!flags->server.empty() && !absl::StartsWith(flags->server, "127.0.0.1:") &&
      !absl::StartsWith(flags->server, "localhost:")) {
    return usage_error(
        absl::StrCat("--server ", flags->server, " is not on 127.0.0.1 (loopback only)"));
  }
  if (!flags->spawn_server.empty() && flags->data_dir.empty()) {
    return usage_error("--spawn-server needs --data-dir");
  }
  // Half a key pair, a certificate without a CA, or an unreadable token are
  // the channel's own checks: made here, so they are usage errors too.
  if (absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
          topos::client::ChannelCredentialsFor(flags->security);
      !credentials.ok()) {
    return usage_error(std::string(credentials.status().message()));
  }
  if (absl::StatusOr<std::string> token = topos::client::TokenFor(flags->security); !token.ok()) {
    return usage_error(std::string(token.status().message()));
  }
  if (flags->worker_threads == 0) {
    flags->worker_threads = std::max(1u, std::thread::hardware_concurrency());
  }
  return -1;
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
    options.security = flags.security;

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
  if (const int exit_code = ParseFlags(argc, argv, &flags); exit_code >= 0) return exit_code;
  return Run(flags);
}
