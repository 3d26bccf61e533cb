// The place half of topos-eval: a traversal's descriptors replayed through a
// PlaceDetector (one stream per traversal), then every traversal's detected
// places replayed, in order, through one PlaceMemory, and the decisions
// scored. Detection does not depend on τ_r or on subplaces, so a τ_r sweep
// detects once and replays only the (cheap) memory part.
//
// Frame ids: FrameId(traversal, frame) puts the traversal in the high half
// and frame + 1 in the low half, so ids increase along each stream and every
// learned frame says where it came from.
//
// Learn traversals are learned (every detected place becomes a new place:
// PlaceMemory::Learn); revisit traversals are observed (recognise-or-learn:
// PlaceMemory::Observe).
//
// Counting rule for place recognition (revisit traversals only). For a
// detected place D on a revisit, let Prior be the learned frames the memory
// held before D (so D's own frames never count, even after a merge):
//   * D "has a counterpart" iff at least half of D's frames have a
//     ground-truth counterpart (traversal.h) among Prior;
//   * a recognition of D as learned place Q is TRUE iff at least half of D's
//     frames have a counterpart among Q's frames in Prior, FALSE otherwise;
//   * precision = true recognitions / recognitions;
//     recall = true recognitions / revisit places that have a counterpart.
//   (No recognition gives precision 0 by convention; the counts are always
//   reported next to the ratios.)
// Per-traversal counts follow the thesis's Table 2.3: detected places (those
// without a counterpart, i.e. first-time visits, in parentheses), places
// learned, places recognised (T true + F false). A learn traversal learns
// every place it detects.
//
// Thread-safety: plain functions; each call owns its state.
#ifndef TOPOS_BENCH_LIB_PLACE_REPLAY_H_
#define TOPOS_BENCH_LIB_PLACE_REPLAY_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/lib/traversal.h"
#include "core/detected_place.h"
#include "core/frame_features.h"
#include "core/place_detector.h"
#include "core/place_memory.h"

namespace topos::bench {

uint64_t FrameId(int traversal, int frame);
// (traversal, frame) of a FrameId.
std::pair<int, int> FromFrameId(uint64_t id);

struct PlaceDecisionRecord {
  int traversal = 0;
  std::vector<int> frames;  // frame indices in that traversal
  bool recognized = false;
  uint64_t place_id = 0;
  double score = 0.0;
  bool has_counterpart = false;
  bool correct = false;  // a true recognition
};

struct PlaceMetrics {
  int revisit_places = 0;
  int with_counterpart = 0;
  int recognitions = 0;
  int true_recognitions = 0;
  int false_recognitions = 0;
  double precision = 0.0;
  double recall = 0.0;
  int learned_places = 0;  // size of the map at the end
};

// Thesis Table 2.3, one traversal.
struct TraversalCounts {
  std::string traversal;
  bool learn = false;  // a learn traversal (Learn, never recognises)
  int detected = 0;
  int first_time = 0;  // detected places without a counterpart in the map
  int learned = 0;
  int true_recognitions = 0;
  int false_recognitions = 0;
};

// The counting rule over decision records already marked with
// has_counterpart / correct: every record of a traversal >= first_revisit
// (or only of `traversal` when it is >= 0). learned_places is left 0.
PlaceMetrics CountRecognitions(const std::vector<PlaceDecisionRecord>& decisions, int first_revisit,
                               int traversal = -1);

// Table 2.3 counts of traversal `traversal` from its decision records.
TraversalCounts CountTraversal(const std::vector<PlaceDecisionRecord>& decisions, int traversal,
                               const std::string& name, bool learn);

// One traversal's detection.
struct DetectedTraversal {
  std::vector<DetectedPlace> places;  // frame ids are FrameId(traversal, frame)
  std::vector<double> push_seconds;   // PlaceDetector::Push time, per frame
};

// Pushes every frame of traversal `traversal`, then Finish(). Errors from
// the detector (bad descriptors, bad options) are returned.
absl::StatusOr<DetectedTraversal> DetectPlaces(int traversal,
                                               const std::vector<FrameFeatures>& features,
                                               const PlaceDetectorOptions& options);

struct ReplayResult {
  std::vector<PlaceDecisionRecord> decisions;  // every detected place, all traversals
  PlaceMetrics overall;                        // all revisit traversals
  std::vector<PlaceMetrics> per_revisit;       // one per revisit traversal
  std::vector<TraversalCounts> counts;         // one per traversal
  std::vector<double> decision_seconds;        // PlaceMemory Learn/Observe time, per place
};

// Replays `detected` (all traversals, learn ones first: the first
// `first_revisit`) into a fresh PlaceMemory. `subplaces` false keeps one
// subplace of all frames per place (the thesis's "without subplaces").
// `names` has one entry per traversal; `ground_truth` uses the same order.
absl::StatusOr<ReplayResult> ReplayMemory(const std::vector<DetectedTraversal>& detected,
                                          const std::vector<std::string>& names, int first_revisit,
                                          const PlaceMemoryOptions& memory, bool subplaces,
                                          const CorrespondenceTable& ground_truth, int tolerance);

// Scores decisions made elsewhere (a server), given in decision order with
// traversal, frames, recognized and place_id set. The map's content before
// each decision is rebuilt from the earlier ones (a learned place holds its
// frames; a recognition adds the detected place's frames to the recognised
// place); has_counterpart and correct are then set by the counting rule for
// every record of a traversal >= first_revisit.
void ScoreDecisionsInOrder(const CorrespondenceTable& ground_truth, int first_revisit,
                           int tolerance, std::vector<PlaceDecisionRecord>* records);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_PLACE_REPLAY_H_
