// topos-eval --server: the place half of the evaluation replayed through a
// running topos-server (client/navigation_client.h) instead of in-process.
//
// One new map (`map_id`, created with `config`; it must not exist yet) gets
// every traversal in order, each as its own Navigate session (robot id
// "eval-<traversal index>"), frame i sent as sequence number i + 1 (the
// frame's file bytes, or a PNG of an in-memory frame). The session is
// half-closed at the end of the traversal, so the server closes its last
// place, as the in-process replay's PlaceDetector::Finish() does.
//
// What is scored comes from the events alone: PlaceDetected gives a place's
// first and last frame; its frames are those in between whose FrameResult was
// not UNINFORMATIVE (the detector's members: uninformative frames are never
// members, every informative frame between a place's first and last one is).
// The decision that follows (PlaceLearned / PlaceRecognized) gives the place.
// The map's content is rebuilt from the decisions (a learned place holds its
// frames; a recognition adds the detected place's frames to the recognised
// place), and the counting rule of place_replay.h is applied to it.
//
// Differences from the in-process run: the server has no learn-only mode, so
// learn traversals are observed too (a recognition there is reported in the
// Table 2.3 counts, as the thesis reports first-visit recognitions); τ_r and
// subplaces are the map's (no sweep); no frame-level retrieval. The timing
// row's descriptor columns hold the server's whole processing_time per frame
// (decode, descriptor, detection, memory); its other columns stay 0.
//
// Not thread-safe; one call at a time per map.
#ifndef TOPOS_BENCH_LIB_SERVER_REPLAY_H_
#define TOPOS_BENCH_LIB_SERVER_REPLAY_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/lib/evaluation.h"
#include "bench/lib/localisation_metrics.h"
#include "client/channel_security.h"
#include "topos/v1/map.pb.h"

namespace topos::bench {

struct ServerReplayOptions {
  std::string target;  // host:port
  client::ChannelSecurity security;  // TLS and token; default plaintext
  std::string map_id;  // [a-z][a-z0-9-]{0,62}, a map that does not exist yet
  topos::v1::MapConfig config;
  // Names for the report (the map's resolved settings).
  std::string illumination;
  double tau_r = 0.0;
  bool subplaces = true;
  // Localisation scoring (localisation_metrics.h).
  int max_fine_place_frames = kDefaultMaxFinePlaceFrames;
};

// Errors: UNAVAILABLE (and the server's message) when the server cannot be
// reached; ALREADY_EXISTS when `map_id` exists with another configuration;
// INVALID_ARGUMENT for bad inputs or a frame the server rejected (naming the
// traversal and frame).
absl::StatusOr<EvaluationReport> RunServerEvaluation(const std::vector<Traversal>& learn,
                                                     const std::vector<Traversal>& revisit,
                                                     const CorrespondenceTable& ground_truth,
                                                     int tolerance,
                                                     const ServerReplayOptions& options);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_SERVER_REPLAY_H_
