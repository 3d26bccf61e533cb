// Stalled readers: N robots that open a Navigate stream and send frames as
// fast as the server takes them but never read an event, held for a while,
// so the server's memory per stalled stream can be read from /proc.
//
// What a stalled stream can make the server hold (server/navigate_reactor.h):
// stream_queue_depth frames read, max_pending_events events written but not
// taken, and what gRPC's HTTP/2 transport accepts beyond what the server
// reads (its flow-control windows; topos-server's --stream-window-bytes and
// --grpc-memory-bytes bound them). Frames are small JPEGs padded with
// comment segments to `frame_bytes`, so the bytes are large and the decode
// is cheap: the run measures buffering, not the pipeline.
//
// Thread-safety: RunStalledReaders is reentrant; it joins every thread it
// starts before returning.
#ifndef TOPOS_BENCH_LIB_STALLED_READERS_H_
#define TOPOS_BENCH_LIB_STALLED_READERS_H_

#include <cstdint>
#include <functional>
#include <string>

#include "absl/status/statusor.h"

namespace topos::bench {

struct StallOptions {
  // host:port of the server (loopback only).
  std::string target;
  int streams = 32;
  // Bytes of each encoded frame (JPEG plus comment padding).
  int frame_bytes = 256 << 10;
  // How long the streams stay stalled before `measure` runs.
  double hold_s = 10.0;
  // Map ids are <map_prefix>-<i>; they must not exist yet.
  std::string map_prefix = "stall";

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

struct StallResult {
  int streams_opened = 0;
  // Frames whose Write the client's gRPC completed (what left the client;
  // the server holds or has processed them).
  int64_t frames_written = 0;
  int64_t bytes_written = 0;
  // Streams that ended before the run cancelled them (first status kept).
  int ended_early = 0;
  std::string first_end;
};

// Opens the streams, lets them stall for options.hold_s, calls `measure`
// (e.g. reads the server's RSS) while every stream is still open, then
// cancels them all.
absl::StatusOr<StallResult> RunStalledReaders(const StallOptions& options,
                                              const std::function<void()>& measure);

// A `width` x `height` JPEG padded with COM segments to `bytes` (or left
// as it is when it is larger).
std::string PaddedJpeg(int width, int height, int bytes);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_STALLED_READERS_H_
