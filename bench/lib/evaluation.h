// Evaluation harness behind topos-eval: replays image sequences through the
// core pipeline (bubble descriptor -> place detector -> place memory)
// in-process into one map, traversal after traversal, and scores
//   (1) place-level recognition on the revisit traversals, and
//   (2) frame-level retrieval of the bubble descriptor and of the peer
//       baselines (bench/lib/baselines.h), first learn traversal as the
//       reference, each revisit traversal as the queries.
//
// Traversals. A traversal is a folder of frames (jpg/jpeg/png) taken in
// file-name order. Learn traversals are learned (every detected place
// becomes a new place: PlaceMemory::Learn); revisit traversals are observed
// (recognise-or-learn: PlaceMemory::Observe), in the order given. Each
// traversal gets a fresh PlaceDetector (a new stream).
//
// Ground truth: a CorrespondenceTable whose rows say "these frames of these
// traversals show the same spot" (by index: row i = frame i of every
// traversal; or a CSV whose columns are named after the traversal folders,
// as GardensPoint's ground_truth_frame_correspondence.csv). Frame f of
// traversal t and frame g of traversal u (t != u) are counterparts iff some
// row holds (t, f) and (u, g') with |g - g'| <= tolerance.
//
// Counting rule for place recognition (revisit traversals only). For a
// detected place D on a revisit, let Prior be the learned frames the memory
// held before D (so D's own frames never count, even after a merge):
//   * D "has a counterpart" iff at least half of D's frames have a
//     counterpart among Prior;
//   * a recognition of D as learned place Q is TRUE iff at least half of D's
//     frames have a counterpart among Q's frames in Prior, FALSE otherwise;
//   * precision = true recognitions / recognitions;
//     recall = true recognitions / revisit places that have a counterpart.
//   (No recognition gives precision 0 by convention; the counts are always
//   reported next to the ratios.)
//
// Thread-safety: plain functions; each call owns its state.
#ifndef TOPOS_BENCH_LIB_EVALUATION_H_
#define TOPOS_BENCH_LIB_EVALUATION_H_

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/lib/retrieval_metrics.h"
#include "core/bubble_descriptor.h"
#include "core/place_detector.h"
#include "core/place_memory.h"
#include "opencv2/core.hpp"

namespace topos::bench {

// One traversal: a name (the folder's base name) and its frames.
struct Traversal {
  std::string name;
  std::vector<std::string> frame_paths;  // decoded lazily, in this order
  // In-memory frames (tests): used instead of frame_paths when non-empty.
  std::vector<cv::Mat> frames;

  int size() const { return static_cast<int>(frames.empty() ? frame_paths.size() : frames.size()); }
};

// Lists the frames of `dir`. INVALID_ARGUMENT if it is not a folder or holds
// no image.
absl::StatusOr<Traversal> LoadTraversal(const std::string& dir);

// Rows of corresponding frames; traversal indices refer to the evaluation's
// traversal order (learn traversals first, then revisits).
class CorrespondenceTable {
 public:
  // Row i = frame i of every traversal that has one.
  static CorrespondenceTable ByIndex(const std::vector<int>& traversal_sizes);

  // Parses a CSV with a header row; a column whose header equals a
  // traversal's name maps that traversal; its cells are frame file names
  // (a leading folder is ignored) or frame indices. Columns of other names
  // are ignored. INVALID_ARGUMENT naming the line for a malformed file, an
  // unknown frame, or fewer than two traversals mapped.
  static absl::StatusOr<CorrespondenceTable> FromCsv(const std::string& csv_text,
                                                     const std::vector<Traversal>& traversals);

  // Frames of traversal `to` that are counterparts of frame `frame` of
  // traversal `from` (tolerance applied), ascending, deduplicated.
  std::vector<int> Counterparts(int from, int frame, int to, int tolerance) const;

  // (query, reference) index pairs between two traversals, tolerance 0.
  std::vector<std::pair<int, int>> Pairs(int query_traversal, int reference_traversal) const;

 private:
  explicit CorrespondenceTable(int traversal_count) : rows_of_(traversal_count) {}
  // rows_[r][t] = frame index of traversal t in row r, or -1.
  std::vector<std::vector<int>> rows_;
  // rows_of_[t][frame] = rows holding that frame.
  std::vector<std::map<int, std::vector<int>>> rows_of_;
  void AddRow(std::vector<int> row);
};

struct EvaluationConfig {
  BubbleDescriptorOptions descriptor;
  PlaceDetectorOptions detector;
  PlaceMemoryOptions memory;
  // Keep only one subplace per place (all its frames): the thesis's
  // "without subplaces" comparison.
  bool subplaces = true;
  // False: frame-level retrieval only (no detector, no memory).
  bool places = true;
  int tolerance = 2;
  // Frame-level baselines to run: any of "thumbnail", "orb".
  std::vector<std::string> baselines = {"thumbnail", "orb"};
  // Opt-in retrieval rows with descriptors standardised per dimension
  // (core/descriptor_normalizer.h), fitted on the first learn traversal's
  // own frames: "bubble_z_l2", "bubble_z_cos" (all 600 dimensions),
  // "bubble_z_cos_nohue" (intensity block only), "bubble_z_cos_nohue_nodc"
  // (also without the DC harmonic), "bubble_zt_*" (the same, each traversal
  // standardised by its own statistics), "bubble_zb_cos_nohue" (each block
  // first standardised per frame), and, when the thumbnail baseline runs,
  // "bubble_z_nohue+thumbnail" (each distance matrix divided by its median,
  // then summed). The place pipeline is unaffected.
  bool zscore_rows = false;
};

// The thesis's settings for the adaptive-gamma runs (original-system.md
// §2.3, Fr site: τ_w 3, τ_n 3, τ_κ 0.8, τ_κHue 0.5, τ_μ 0.2, τ_σ 0.001,
// τ_p 15; τ_r 1.8 of Table 2.3; f = 466 px at 640).
EvaluationConfig ThesisConfig();
// Every core default as it is.
EvaluationConfig DefaultConfig();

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

struct RetrievalRow {
  std::string method;     // "bubble_chi2", "bubble_pearson", "thumbnail", "orb", bubble_z_*
  std::string query;      // revisit traversal name
  std::string reference;  // first learn traversal name
  RetrievalMetrics metrics;
};

struct EvaluationReport {
  PlaceMetrics places;
  std::vector<PlaceDecisionRecord> decisions;  // every detected place, all traversals
  std::vector<RetrievalRow> retrieval;         // bubble rows first
  std::vector<std::string> learn_names, revisit_names;
  int tolerance = 0;
  bool places_evaluated = true;  // false for retrieval-only runs
};

// Runs the whole evaluation. `ground_truth` uses the order learn traversals
// then revisit traversals. Errors: INVALID_ARGUMENT for empty inputs or bad
// options, or an undecodable frame (naming traversal and frame).
absl::StatusOr<EvaluationReport> RunEvaluation(const std::vector<Traversal>& learn,
                                               const std::vector<Traversal>& revisit,
                                               const CorrespondenceTable& ground_truth,
                                               const EvaluationConfig& config);

// One JSON document: precision, recall, recall_at_1 first (place-level
// precision and recall, frame-level Recall@1 of bubble_chi2 on the first
// revisit), then counts, per-method retrieval and every decision.
std::string ReportToJson(const EvaluationReport& report);
// Markdown tables: place-level figures, then frame-level retrieval.
std::string ReportToMarkdown(const EvaluationReport& report);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_EVALUATION_H_
