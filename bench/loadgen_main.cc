// topos-loadgen: server throughput under N concurrent robot streams.
//
//   topos-loadgen (--server 127.0.0.1:PORT [--server-pid PID] |
//                  --spawn-server PATH --data-dir DIR)
//                 [--streams 1,8,32] [--shared-map] [--frames-per-stream 200]
//                 [--duration|--seconds 30] [--worker-threads N] [--width 640 --height 480]
//                 [--gardens-point DIR] [--robots 64 --fps 10] [--json]
//                 [--find-capacity [--max-robots 256] [--max-p99-ms 100]
//                                  [--max-late-fraction 0.01] [--probe-attempts 2]]
//                 [--tls-ca CA.pem [--tls-cert C.pem --tls-key K.pem]] [--token-file F]
//
// Saturated (default): for each stream count, N Navigate streams of 640x480
// JPEGs sent as fast as the server accepts them (gRPC flow control), then
// the in-process pipeline (decode + BubbleDescriptor + PlaceDetector) on
// --worker-threads threads over as many frames. Prints a Markdown table:
// frames/s, latency from send to FrameResult (p50/p95/p99), server CPU over
// the run (utime+stime from /proc/<pid>/stat) and peak RSS (VmHWM), and
// gRPC / in-process throughput.
//
// Paced (--fps F > 0; --robots is --streams by another name): each robot
// sends F frames/s, spread over the frame period, and latency runs from a
// frame's due time to its FrameResult (bench/lib/load_generator.h). The
// table gives p50/p95/p99/max latency, late frames, and server CPU per frame.
// Loopback only; every run is bounded by --frames-per-stream and --duration.
//
// --find-capacity: the largest robot count sustained at --fps (default 10)
// with p99 < --max-p99-ms, no gRPC error and at most --max-late-fraction of
// the frames late, by doubling then bisection up to --max-robots, a count
// failing --probe-attempts probes in a row before it counts as not sustained
// (bench/lib/capacity_search.h). Each probe runs for --seconds (its frame
// budget is fps x seconds; --frames-per-stream is refused) on maps of its
// own, created for it: a reused map would have learned the earlier probes'
// places, so later probes would recognise against a bigger memory and the
// probes would not measure the same thing. The server process is the same
// one throughout (its peak RSS is a high-water mark over the probes so far).
//
// --json: stdout carries only JSON, one object per line: one per run row
// (per probe with --find-capacity, with "sustained" and "reason"), and with
// --find-capacity a last one with "capacity_robots"; the table and the
// header go to stderr.
//
// A secured --server takes the client options of topos-client (TLS, mutual
// TLS, a bearer token; client/channel_security.h) with the same environment
// variables (TOPOS_TLS_CA, TOPOS_TOKEN); the token needs the admin role
// (the run creates its maps). Arguments are parsed with CLI11; --help lists
// them; a usage error exits with 2, a failed run with 1 (an unsustained
// probe of --find-capacity is a finding, not a failure).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "base/allocator_tuning.h"
#include "bench/lib/capacity_search.h"
#include "bench/lib/json_string.h"
#include "bench/lib/load_generator.h"
#include "bench/lib/spawned_server.h"
#include "client/channel_security.h"

namespace {

using topos::bench::JsonString;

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
  bool json = false;
  bool find_capacity = false;
  int max_robots = 256;
  int probe_attempts = 2;
  topos::bench::SustainCriteria criteria;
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
  CLI::Option* streams_option = app.add_option("--streams", flags->streams, streams_help)
                                    ->delimiter(',')
                                    ->check(CLI::Range(1, 256));
  CLI::Option* robots_option =
      app.add_option("--robots", flags->streams, "--streams by another name (paced runs)")
          ->delimiter(',')
          ->check(CLI::Range(1, 256))
          ->excludes(streams_option);
  app.add_flag("--shared-map", flags->shared_map, "every stream navigates one map");
  CLI::Option* frames_option = app.add_option("--frames-per-stream", flags->frames_per_stream,
                                              "frames each stream sends at most (default 200)")
                                   ->check(CLI::Range(1, 1000000));
  app.add_option("--duration,--seconds", flags->duration_s,
                 "seconds each stream count (or capacity probe) runs at most (default 30)")
      ->check(CLI::Range(0.001, 3600.0));
  app.add_option("--worker-threads", flags->worker_threads,
                 "in-process pipeline and spawned server threads (default: cores)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--width", flags->width, "frame width in pixels (default 640)")
      ->check(CLI::Range(16, 8192));
  app.add_option("--height", flags->height, "frame height in pixels (default 480)")
      ->check(CLI::Range(16, 8192));
  CLI::Option* fps =
      app.add_option("--fps", flags->fps,
                     "paced: frames/s per robot, (0, 1000] (default: saturated; 10 with "
                     "--find-capacity)")
          ->check(CLI::Range(0.001, 1000.0));
  app.add_flag("--json", flags->json,
               "stdout: one JSON object per run row (and the capacity), table on stderr");
  CLI::Option* find_capacity =
      app.add_flag("--find-capacity", flags->find_capacity,
                   "search the largest robot count sustained at --fps (doubling, then bisection)")
          ->excludes(streams_option)
          ->excludes(robots_option)
          ->excludes(frames_option);
  app.add_option("--max-robots", flags->max_robots,
                 "--find-capacity: the largest count probed, 1..256 (default 256)")
      ->check(CLI::Range(1, 256))
      ->needs(find_capacity);
  app.add_option("--probe-attempts", flags->probe_attempts,
                 "--find-capacity: probes of a count before it counts as not sustained, 1..5 "
                 "(default 2: one neighbour's stall does not end the search)")
      ->check(CLI::Range(1, 5))
      ->needs(find_capacity);
  app.add_option("--max-p99-ms", flags->criteria.max_p99_ms,
                 "--find-capacity: sustained needs p99 latency below this (default 100)")
      ->check(CLI::Range(0.001, 1e6))
      ->needs(find_capacity);
  app.add_option("--max-late-fraction", flags->criteria.max_late_fraction,
                 "--find-capacity: sustained allows this fraction of late frames (default 0.01)")
      ->check(CLI::Range(0.0, 1.0))
      ->needs(find_capacity);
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
  if (flags->find_capacity) {
    if (fps->count() == 0) flags->fps = 10.0;
    // Each probe runs for --seconds: its frame budget is what that takes.
    flags->frames_per_stream =
        static_cast<int>(std::min(1e6, std::ceil(flags->fps * flags->duration_s)));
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

// A JSON number (finite; NaN and infinities have no JSON spelling).
std::string JsonNumber(double value) { return std::isfinite(value) ? Format(value, 3) : "null"; }

// The server the runs go to, and its pid for /proc (0: unknown).
struct Target {
  std::string address;
  int pid = 0;
};

// One run of `streams` robots, with the server's usage over it.
struct Measured {
  int streams = 0;
  topos::bench::LoadResult load;
  std::optional<double> server_cpu_s;         // utime + stime over the run
  std::optional<double> server_peak_rss_mib;  // VmHWM after the run
};

absl::StatusOr<Measured> Measure(const Flags& flags, const Target& target, int streams,
                                 const std::string& map_prefix,
                                 const std::vector<std::string>& jpegs) {
  topos::bench::LoadOptions options;
  options.target = target.address;
  options.streams = streams;
  options.shared_map = flags.shared_map;
  options.frames_per_stream = flags.frames_per_stream;
  options.duration_s = flags.duration_s;
  options.fps = flags.fps;
  options.map_prefix = map_prefix;
  options.security = flags.security;

  auto usage = [&]() -> absl::StatusOr<topos::bench::ProcessUsage> {
    if (target.pid <= 0) return absl::NotFoundError("no pid");
    return topos::bench::ReadProcessUsage(target.pid);
  };
  absl::StatusOr<topos::bench::ProcessUsage> before = usage();
  absl::StatusOr<topos::bench::LoadResult> load = topos::bench::RunLoad(options, jpegs);
  if (!load.ok()) return load.status();
  absl::StatusOr<topos::bench::ProcessUsage> after = usage();
  Measured measured;
  measured.streams = streams;
  measured.load = *std::move(load);
  if (before.ok() && after.ok()) {
    measured.server_cpu_s = after->cpu_s - before->cpu_s;
    measured.server_peak_rss_mib = after->peak_rss_kb / 1024.0;
  }
  return measured;
}

// The run's row as one JSON object (no newline); `extra` is appended as
// further members (",\"key\":value...").
std::string JsonRow(const Flags& flags, const Measured& m, const std::string& extra) {
  const topos::bench::LoadResult& load = m.load;
  std::string errors;
  for (const auto& [code, count] : load.errors_by_code) {
    absl::StrAppend(&errors, errors.empty() ? "" : ",", JsonString(code), ":", count);
  }
  std::optional<double> cpu_per_frame;
  if (m.server_cpu_s && load.frame_results > 0) {
    cpu_per_frame = 1000.0 * *m.server_cpu_s / load.frame_results;
  }
  auto optional = [](std::optional<double> v) { return v ? JsonNumber(*v) : "null"; };
  return absl::StrCat(
      "{\"robots\":", m.streams, ",\"fps\":", JsonNumber(flags.fps),
      ",\"shared_map\":", flags.shared_map ? "true" : "false",
      ",\"offered_fps\":", JsonNumber(m.streams * flags.fps), ",\"frames_sent\":", load.frames_sent,
      ",\"frames\":", load.frame_results, ",\"achieved_fps\":", JsonNumber(load.frames_per_s),
      ",\"p50_ms\":", JsonNumber(load.latency_p50_ms),
      ",\"p95_ms\":", JsonNumber(load.latency_p95_ms),
      ",\"p99_ms\":", JsonNumber(load.latency_p99_ms),
      ",\"max_ms\":", JsonNumber(load.latency_max_ms), ",\"late_frames\":", load.late_frames,
      ",\"errors\":{", errors, "}", ",\"server_cpu_s\":", optional(m.server_cpu_s),
      ",\"server_cpu_ms_per_frame\":", optional(cpu_per_frame),
      ",\"server_peak_rss_mib\":", optional(m.server_peak_rss_mib), extra, "}");
}

// The paced table's row (the saturated one has the in-process column too).
std::string PacedTableRow(const Flags& flags, const Measured& m) {
  const topos::bench::LoadResult& load = m.load;
  std::string cpu_s = "n/a", cpu_pct = "n/a", cpu_per_frame = "n/a", rss = "n/a";
  if (m.server_cpu_s) {
    cpu_s = Format(*m.server_cpu_s, 1);
    cpu_pct = Format(100.0 * *m.server_cpu_s / load.wall_s, 0);
    if (load.frame_results > 0) {
      cpu_per_frame = Format(1000.0 * *m.server_cpu_s / load.frame_results, 2);
    }
    rss = Format(*m.server_peak_rss_mib, 0);
  }
  return absl::StrCat("| ", m.streams, " | ", Format(flags.fps, 1), " | ",
                      Format(m.streams * flags.fps, 0), " | ", load.frame_results, " | ",
                      Format(load.frames_per_s, 1), " | ", Format(load.latency_p50_ms, 1), " | ",
                      Format(load.latency_p95_ms, 1), " | ", Format(load.latency_p99_ms, 1), " | ",
                      Format(load.latency_max_ms, 1), " | ", load.late_frames, " | ",
                      load.frame_errors + load.failed_streams, " | ", cpu_s, " | ", cpu_pct, " | ",
                      cpu_per_frame, " | ", rss, " |");
}

// PacedTableRow's columns, and the Markdown rule under them.
constexpr char kPacedColumns[] =
    "| robots | fps each | offered frames/s | frames | achieved frames/s | p50 ms | p95 ms | "
    "p99 ms | max ms | late frames | errors | server CPU s | server CPU % | "
    "server CPU ms/frame | server peak RSS MiB |";
constexpr char kPacedRule[] =
    "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|";

// True (and a message on stderr) when some frame or stream of the run failed.
bool ReportFailures(const Measured& m) {
  const topos::bench::LoadResult& load = m.load;
  if (load.frame_results == load.frames_sent && load.frame_errors == 0 &&
      load.failed_streams == 0) {
    return false;
  }
  std::fprintf(stderr,
               "topos-loadgen: %d streams: %lld sent, %lld results, %lld frame errors, "
               "%d failed streams%s%s\n",
               m.streams, static_cast<long long>(load.frames_sent),
               static_cast<long long>(load.frame_results),
               static_cast<long long>(load.frame_errors), load.failed_streams,
               load.failed_streams > 0 ? ": " : "", load.first_failure.c_str());
  return true;
}

// --find-capacity: probes as bench/lib/capacity_search.h says, a row each,
// then the result.
int FindCapacity(const Flags& flags, const Target& target, const std::string& run_tag,
                 const std::vector<std::string>& jpegs, FILE* text) {
  std::fprintf(text,
               "capacity search at %s frames/s per robot, up to %d robots, %s s per probe; "
               "sustained: every frame answered, no gRPC error, p99 < %s ms, late frames <= "
               "%s %%\n\n",
               Format(flags.fps, 1).c_str(), flags.max_robots, Format(flags.duration_s, 1).c_str(),
               Format(flags.criteria.max_p99_ms, 1).c_str(),
               Format(100.0 * flags.criteria.max_late_fraction, 1).c_str());
  std::fprintf(text, "| probe | sustained | reason %s\n|---:|---|---%s\n", kPacedColumns,
               kPacedRule);
  std::fflush(text);
  int probe_index = 0;
  absl::StatusOr<topos::bench::CapacityResult> result =
      topos::bench::FindCapacity(flags.max_robots, flags.probe_attempts, [&](int robots) -> absl::StatusOr<bool> {
        ++probe_index;
        // Fresh maps for every probe (the file comment says why).
        absl::StatusOr<Measured> m = Measure(
            flags, target, robots, absl::StrCat(run_tag, "-p", probe_index, "-r", robots), jpegs);
        if (!m.ok()) {
          return absl::Status(m.status().code(),
                              absl::StrCat(robots, " robots: ", m.status().message()));
        }
        std::string why;
        const bool sustained = topos::bench::Sustained(m->load, flags.criteria, &why);
        std::fprintf(text, "| %d | %s | %s %s\n", probe_index, sustained ? "yes" : "no",
                     sustained ? "" : why.c_str(), PacedTableRow(flags, *m).c_str());
        std::fflush(text);
        if (flags.json) {
          std::printf("%s\n", JsonRow(flags, *m,
                                      absl::StrCat(",\"probe\":", probe_index,
                                                   ",\"sustained\":", sustained ? "true" : "false",
                                                   ",\"reason\":", JsonString(why)))
                                  .c_str());
          std::fflush(stdout);
        }
        return sustained;
      });
  if (!result.ok()) {
    std::fprintf(stderr, "topos-loadgen: %s\n", std::string(result.status().message()).c_str());
    return 1;
  }
  std::fprintf(text, "\ncapacity: %d robots at %s frames/s each (%zu probes)\n",
               result->capacity_robots, Format(flags.fps, 1).c_str(), result->probes.size());
  if (flags.json) {
    std::printf(
        "{\"capacity_robots\":%d,\"fps\":%s,\"max_robots\":%d,\"max_p99_ms\":%s,"
        "\"max_late_fraction\":%s,\"seconds\":%s,\"shared_map\":%s,\"probes\":%zu}\n",
        result->capacity_robots, JsonNumber(flags.fps).c_str(), flags.max_robots,
        JsonNumber(flags.criteria.max_p99_ms).c_str(),
        JsonNumber(flags.criteria.max_late_fraction).c_str(), JsonNumber(flags.duration_s).c_str(),
        flags.shared_map ? "true" : "false", result->probes.size());
  }
  std::fflush(stdout);
  return 0;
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
  Target target{flags.server, flags.server_pid};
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
    target = {spawned->target(), spawned->pid()};
  }

  // With --json, stdout carries only JSON lines; the human text goes aside.
  FILE* text = flags.json ? stderr : stdout;
  const bool paced = flags.fps > 0.0;
  std::fprintf(
      text, "frames: %s; server %s (pid %s), %d worker threads, %s, %s\n\n", source.c_str(),
      target.address.c_str(), target.pid > 0 ? std::to_string(target.pid).c_str() : "unknown",
      flags.worker_threads,
      flags.shared_map ? "one map shared by all streams" : "one map per stream",
      paced ? absl::StrCat("paced at ", Format(flags.fps, 1), " frames/s per robot").c_str()
            : "saturated (as fast as the server accepts)");
  const std::string run_tag =
      absl::StrCat("load", ::getpid(), "-",
                   std::chrono::system_clock::now().time_since_epoch() / std::chrono::seconds(1));
  if (flags.find_capacity) return FindCapacity(flags, target, run_tag, *jpegs, text);

  if (paced) {
    std::fprintf(text, "%s\n%s\n", kPacedColumns, kPacedRule);
  } else {
    std::fprintf(text,
                 "| streams | frames | gRPC frames/s | p50 ms | p95 ms | p99 ms | server CPU s | "
                 "server CPU %% | server peak RSS MiB | in-process frames/s | gRPC / in-process |\n"
                 "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  }
  std::fflush(text);

  int exit_code = 0;
  for (int streams : flags.streams) {
    absl::StatusOr<Measured> m =
        Measure(flags, target, streams, absl::StrCat(run_tag, "-s", streams), *jpegs);
    if (!m.ok()) {
      std::fprintf(stderr, "topos-loadgen: %d streams: %s\n", streams,
                   std::string(m.status().message()).c_str());
      return 1;
    }
    const topos::bench::LoadResult& load = m->load;
    std::string extra;
    if (paced) {
      std::fprintf(text, "%s\n", PacedTableRow(flags, *m).c_str());
    } else {
      absl::StatusOr<topos::bench::PipelineResult> pipeline = topos::bench::RunInProcessPipeline(
          *jpegs, flags.worker_threads, streams, flags.frames_per_stream, flags.duration_s);
      if (!pipeline.ok()) {
        std::fprintf(stderr, "topos-loadgen: in-process pipeline: %s\n",
                     std::string(pipeline.status().message()).c_str());
        return 1;
      }
      std::string cpu_s = "n/a", cpu_pct = "n/a", rss = "n/a";
      if (m->server_cpu_s) {
        cpu_s = Format(*m->server_cpu_s, 1);
        cpu_pct = Format(100.0 * *m->server_cpu_s / load.wall_s, 0);
        rss = Format(*m->server_peak_rss_mib, 0);
      }
      std::fprintf(
          text, "| %d | %lld | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", streams,
          static_cast<long long>(load.frame_results), Format(load.frames_per_s, 1).c_str(),
          Format(load.latency_p50_ms, 1).c_str(), Format(load.latency_p95_ms, 1).c_str(),
          Format(load.latency_p99_ms, 1).c_str(), cpu_s.c_str(), cpu_pct.c_str(), rss.c_str(),
          Format(pipeline->frames_per_s, 1).c_str(),
          pipeline->frames_per_s > 0
              ? (Format(100.0 * load.frames_per_s / pipeline->frames_per_s, 0) + " %").c_str()
              : "n/a");
      extra = absl::StrCat(",\"in_process_fps\":", JsonNumber(pipeline->frames_per_s));
    }
    std::fflush(text);
    if (flags.json) {
      std::printf("%s\n", JsonRow(flags, *m, extra).c_str());
      std::fflush(stdout);
    }
    if (ReportFailures(*m)) exit_code = 1;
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
