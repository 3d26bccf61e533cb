// LoadGenerator: drives a running topos-server with N concurrent Navigate
// streams of encoded frames, and runs the same frames through the
// in-process pipeline (decode + BubbleDescriptor + PlaceDetector) so the
// cost of the gRPC path can be stated as a ratio.
//
// Each stream is one robot: its own gRPC channel, one writer thread (the
// sync API's Write blocks on HTTP/2 flow control, which is the server's
// back-pressure) and one reader thread. Two modes:
//   - saturated (fps == 0): frames are written as fast as the server takes
//     them; latency is the time from handing a frame to Write() to reading
//     its FrameResult, so it is mostly queueing (frames in flight /
//     throughput), a throughput test rather than a service time;
//   - paced (fps > 0): each robot is a camera at `fps` frames/s, frame i due
//     at start + phase + (i - 1) / fps (phases spread the robots evenly over
//     one frame period). Latency runs from the frame's due time, not from
//     the Write call, so a server that falls behind is charged for the
//     waiting it causes (no coordinated omission); frames whose Write began
//     more than one period late are counted as late.
// Every run is bounded in count (frames_per_stream) and in time (duration_s,
// plus a hard RPC deadline), so it stops by itself.
//
// Thread-safety: the free functions are reentrant; they own every thread
// they start and join it before returning.
#ifndef TOPOS_BENCH_LIB_LOAD_GENERATOR_H_
#define TOPOS_BENCH_LIB_LOAD_GENERATOR_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/channel_security.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::bench {

struct LoadOptions {
  // host:port of the server (127.0.0.1 only; see Validate()).
  std::string target;
  int streams = 1;
  // true: every stream navigates one map; false: one map per stream.
  bool shared_map = false;
  int frames_per_stream = 200;
  double duration_s = 30.0;
  // Frames per second per stream; 0 sends as fast as the server accepts.
  double fps = 0.0;
  // Map ids are <map_prefix>-<i> (or <map_prefix>-shared); they must not
  // exist yet on the server.
  std::string map_prefix = "load";
  // TLS, client certificate and bearer token for a secured server (the
  // token needs the admin role: the run creates its maps); plaintext
  // without a token by default.
  client::ChannelSecurity security;

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

struct LoadResult {
  int64_t frames_sent = 0;
  int64_t frame_results = 0;
  int64_t frame_errors = 0;
  // Streams whose RPC did not end OK (message of the first one kept).
  int failed_streams = 0;
  std::string first_failure;
  double wall_s = 0.0;
  double frames_per_s = 0.0;  // frame_results / wall_s
  double latency_p50_ms = 0.0;
  double latency_p95_ms = 0.0;
  double latency_p99_ms = 0.0;
  double latency_max_ms = 0.0;
  // Paced mode: frames whose Write began more than one period after they
  // were due (the robot's camera would have dropped or queued them).
  int64_t late_frames = 0;
  // Refusals by gRPC code name ("RESOURCE_EXHAUSTED", ...): each FrameError
  // by its code, and each stream whose RPC did not end OK by its status.
  // Empty when every frame got a result and every stream ended OK.
  std::map<std::string, int64_t> errors_by_code;
};

// Creates map `id` with the default config (30 s deadline); the gRPC code
// carries over (UNAUTHENTICATED, ALREADY_EXISTS, ...).
absl::StatusOr<topos::v1::Map> CreateBenchMap(topos::v1::Topos::Stub* stub, const std::string& id);

// Runs the streams against options.target; `jpegs` are cycled per stream.
absl::StatusOr<LoadResult> RunLoad(const LoadOptions& options,
                                   const std::vector<std::string>& jpegs);

struct PipelineResult {
  int64_t frames = 0;
  double wall_s = 0.0;
  double frames_per_s = 0.0;
};

// The server's per-frame work without gRPC, on the frames RunLoad sends:
// `streams` streams of `frames_per_stream` frames, each decoded, described
// (one shared BubbleDescriptor, default map settings) and pushed in order
// through its own PlaceDetector, on `threads` threads, until done or
// `duration_s` has passed.
absl::StatusOr<PipelineResult> RunInProcessPipeline(const std::vector<std::string>& jpegs,
                                                    int threads, int streams, int frames_per_stream,
                                                    double duration_s);

// `count` JPEGs of width x height: GardensPoint day_right frames (resized)
// when `gardens_point_dir`/day_right holds images, else synthetic-site frames.
// `source` (optional) is set to a description of where they came from.
absl::StatusOr<std::vector<std::string>> LoadFrames(const std::string& gardens_point_dir, int count,
                                                    int width, int height, std::string* source);

// CPU seconds (utime + stime) and memory of a process, from /proc.
struct ProcessUsage {
  double cpu_s = 0.0;
  int64_t rss_kb = 0;       // VmRSS now
  int64_t peak_rss_kb = 0;  // VmHWM (the kernel's high-water mark)
};
absl::StatusOr<ProcessUsage> ReadProcessUsage(int pid);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_LOAD_GENERATOR_H_
