// topos-stall: what robots that never read their events cost the server.
//
//   topos-stall --spawn-server build/bin/topos-server --data-dir DIR
//               [--streams 32] [--frame-bytes 262144] [--hold 10]
//               [--server-flag=--stream-window-bytes=65536 ...]
//
// Starts topos-server on loopback, opens --streams Navigate streams that send
// padded JPEG frames as fast as the server takes them and read nothing
// (bench/lib/stalled_readers.h), holds them --hold seconds, reads the
// server's RSS, then cancels them. Prints one Markdown row and one JSON line:
// frames and MiB the clients' gRPC handed over, server RSS before and while
// stalled, and the growth per stalled stream. Exit status 0, or 2 when the
// run could not be made. Arguments are parsed with CLI11.
#include <cstdio>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "bench/lib/load_generator.h"
#include "bench/lib/spawned_server.h"
#include "bench/lib/stalled_readers.h"

int main(int argc, char** argv) {
  CLI::App app{"Stalled readers: server memory per Navigate stream that never reads its events"};
  std::string server_binary, data_dir;
  std::vector<std::string> server_flags;
  topos::bench::StallOptions options;
  app.add_option("--spawn-server", server_binary, "topos-server binary to start")->required();
  app.add_option("--data-dir", data_dir, "its data directory (must not hold the maps)")
      ->required();
  app.add_option("--streams", options.streams, "stalled streams (1..256)");
  app.add_option("--frame-bytes", options.frame_bytes, "bytes per frame (1024..8 MiB)");
  app.add_option("--hold", options.hold_s, "seconds the streams stay stalled");
  app.add_option("--server-flag", server_flags, "a flag for topos-server (repeatable)");
  CLI11_PARSE(app, argc, argv);
  options.target = "127.0.0.1:0";  // the spawned server's, below
  if (absl::Status s = options.Validate(); !s.ok()) {
    std::fprintf(stderr, "topos-stall: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  // Room for the streams, whatever the server's default limits.
  server_flags.push_back(absl::StrCat("--max-streams=", options.streams + 8));
  auto server = topos::bench::SpawnedServer::Start(server_binary, data_dir, server_flags);
  if (!server.ok()) {
    std::fprintf(stderr, "topos-stall: %s\n", server.status().ToString().c_str());
    return 2;
  }
  options.target = (*server)->target();
  const pid_t pid = (*server)->pid();
  auto before = topos::bench::ReadProcessUsage(pid);
  if (!before.ok()) {
    std::fprintf(stderr, "topos-stall: %s\n", before.status().ToString().c_str());
    return 2;
  }
  absl::StatusOr<topos::bench::ProcessUsage> stalled;
  auto result = topos::bench::RunStalledReaders(
      options, [&] { stalled = topos::bench::ReadProcessUsage(pid); });
  if (!result.ok() || !stalled.ok()) {
    std::fprintf(stderr, "topos-stall: %s\n",
                 (!result.ok() ? result.status() : stalled.status()).ToString().c_str());
    return 2;
  }
  const double mib = 1024.0 * 1024.0;
  const double growth_mib = (stalled->rss_kb - before->rss_kb) / 1024.0;
  std::string flags;
  for (const std::string& flag : server_flags) absl::StrAppend(&flags, flags.empty() ? "" : " ", flag);
  std::printf("| streams | frame KiB | frames handed over | MiB handed over | server RSS before MiB |"
              " RSS stalled MiB | growth per stream MiB | server flags |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  std::printf("| %d | %d | %lld | %.1f | %.1f | %.1f | %.2f | %s |\n", result->streams_opened,
              options.frame_bytes / 1024, static_cast<long long>(result->frames_written),
              result->bytes_written / mib, before->rss_kb / 1024.0, stalled->rss_kb / 1024.0,
              growth_mib / std::max(1, result->streams_opened), flags.c_str());
  std::printf(
      "{\"streams\":%d,\"frame_bytes\":%d,\"frames_written\":%lld,\"bytes_written\":%lld,"
      "\"rss_before_kb\":%lld,\"rss_stalled_kb\":%lld,\"ended_early\":%d}\n",
      result->streams_opened, options.frame_bytes, static_cast<long long>(result->frames_written),
      static_cast<long long>(result->bytes_written), static_cast<long long>(before->rss_kb),
      static_cast<long long>(stalled->rss_kb), result->ended_early);
  if (result->ended_early > 0) {
    std::fprintf(stderr, "topos-stall: %d streams ended before the cancel; first: %s\n",
                 result->ended_early, result->first_end.c_str());
  }
  return 0;
}
