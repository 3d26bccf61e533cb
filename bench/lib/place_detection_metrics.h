// Place-detection scoring against per-frame place labels (thesis §2.8.2,
// Table 2.2): how well the detector cut a traversal into places, before any
// recognition.
//
// Ground truth. Every frame of a traversal may carry a place label (topos-sim
// writes them to labels.csv: frame,index,place_label,x,y,heading); an empty
// label means "no place" (e.g. an unlabelled frame). A ground-truth place G
// is a maximal run of consecutive frames with one non-empty label, so a
// label met twice along the route gives two ground-truth places.
//
// Rule (thesis §2.8.2, τ+ = 2). A detected place D (the set of frame indices
// the detector put in it) is correct for G iff
//     |D ∩ G| / |G| >= 0.5   (D covers at least half of G), and
//     |D| / |G|     <= 2     (D's extent is at most twice G's),
// with |·| counting frames (D's transition frames are not in D). Then
//   precision = detected places that are correct for some G / detected places
//   recall    = ground-truth places for which some detected place is correct
//               / ground-truth places.
// One D may be correct for two short neighbouring G; both then count as
// covered (the rule as the thesis states it). With no detected place the
// precision is 0 by convention; the counts are always reported beside it.
//
// Plain functions and value types; thread-compatible.
#ifndef TOPOS_BENCH_LIB_PLACE_DETECTION_METRICS_H_
#define TOPOS_BENCH_LIB_PLACE_DETECTION_METRICS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace topos::bench {

// A maximal run of one label: frames first..last (inclusive).
struct GroundTruthPlace {
  std::string label;
  int first = 0;
  int last = 0;
  int size() const { return last - first + 1; }
};

// The ground-truth places of a traversal, in frame order. Empty labels
// separate places and belong to none.
std::vector<GroundTruthPlace> GroundTruthPlaces(const std::vector<std::string>& frame_labels);

// True iff `detected` (frame indices, any order, no duplicates) is correct
// for `truth` by the rule above.
bool IsCorrectDetection(const std::vector<int>& detected, const GroundTruthPlace& truth);

struct PlaceDetectionMetrics {
  int detected = 0;             // detected places
  int correct = 0;              // detected places correct for some G
  int ground_truth_places = 0;  // G
  int covered = 0;              // G with a correct detected place
  double precision = 0.0;
  double recall = 0.0;
};

// Scores the detected places of one traversal (each a list of frame indices
// into `frame_labels`) against the labels.
PlaceDetectionMetrics EvaluatePlaceDetection(const std::vector<std::vector<int>>& detected,
                                             const std::vector<std::string>& frame_labels);

// Parses a labels CSV: a header row naming at least a "place_label" column
// and a "frame" (file name; a leading folder is ignored) or "index" (0-based)
// column. A row is matched to a frame by file name when `frame_names` holds
// it, else by index. Returns one label per frame (frame_count of them);
// frames no row names get "". INVALID_ARGUMENT naming the line for a missing
// column, a row with the wrong number of fields, or a frame that does not
// exist. `frame_names` may be empty (in-memory traversals: index only).
absl::StatusOr<std::vector<std::string>> ParsePlaceLabels(
    const std::string& csv_text, const std::vector<std::string>& frame_names, int frame_count);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_PLACE_DETECTION_METRICS_H_
