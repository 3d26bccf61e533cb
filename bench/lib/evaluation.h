// Evaluation harness behind topos-eval: replays image sequences through the
// core pipeline (bubble descriptor -> place detector -> place memory)
// in-process into one map, traversal after traversal, and scores
//   (1) place detection against per-frame place labels, where a traversal
//       has them (bench/lib/place_detection_metrics.h states the rule);
//   (2) place-level recognition on the revisit traversals
//       (bench/lib/place_replay.h states the counting rule and the
//       per-traversal learned / recognised / detected counts);
//   (3) frame-level retrieval of the bubble descriptor and of the peer
//       baselines (bench/lib/baselines.h), first learn traversal as the
//       reference, each revisit traversal as the queries
//       (bench/lib/retrieval_metrics.h: Recall@1, Recall@5, AUC-PR);
//   (4) frame-level localisation of the revisit frames by the place memory's
//       decisions, with the map's granularity, beside two reference systems
//       scored by the same rules (bench/lib/localisation_metrics.h,
//       bench/lib/reference_systems.h);
//   (5) time per frame of the descriptor and of the decisions.
// Traversals and frame ground truth: bench/lib/traversal.h.
//
// The run's headline figures come from the configured pipeline (its
// illumination method, τ_r and subplace mode). Besides them the report holds
// tables over illumination methods × {with, without subplaces} × τ_r: each
// method's descriptors are computed once, its traversals detected once, and
// only the place memory is replayed per τ_r and subplace mode.
//
// Thread-safety: plain functions; each call owns its state.
#ifndef TOPOS_BENCH_LIB_EVALUATION_H_
#define TOPOS_BENCH_LIB_EVALUATION_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/lib/localisation_metrics.h"
#include "bench/lib/place_detection_metrics.h"
#include "bench/lib/place_replay.h"
#include "bench/lib/retrieval_metrics.h"
#include "bench/lib/traversal.h"
#include "bench/lib/traversal_features.h"
#include "core/bubble_descriptor.h"
#include "core/illumination.h"
#include "core/place_detector.h"
#include "core/place_memory.h"

namespace topos::bench {

struct EvaluationConfig {
  BubbleDescriptorOptions descriptor;
  PlaceDetectorOptions detector;
  PlaceMemoryOptions memory;
  // Keep only one subplace per place (all its frames): the thesis's
  // "without subplaces" comparison.
  bool subplaces = true;
  // False: frame-level retrieval only (no detector, no memory).
  bool places = true;
  // False: no frame-level retrieval (sweeps of detector / memory settings).
  bool retrieval = true;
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
  // Localisation: a place of more frames (on one traversal) does not count
  // as a fine localisation (localisation_metrics.h).
  int max_fine_place_frames = kDefaultMaxFinePlaceFrames;
  // The reference systems: "one place per traversal" always, and "fixed
  // segments of N frames" for each N here (reference_systems.h).
  std::vector<int> reference_segment_frames = {10};
  // Sequence-context retrieval rows (retrieval_rows.h, SequenceBandDistances)
  // of the configured method's first row and of the thumbnail baseline, one
  // per band length k here (k > 1; k = 1 is the single-frame row itself).
  std::vector<int> sequence_lengths;
  // Frames decoded and described at once (traversal_features.h). 1 keeps
  // the timing table's per-frame descriptor times free of contention.
  int threads = 1;

  // Tables. τ_r values the place memory is replayed with, besides
  // memory.recognition_threshold (always replayed).
  std::vector<double> tau_r_sweep = {1.0, 1.2, 1.4, 1.6, 1.8};
  // Sweep rows with and without subplaces (false: only `subplaces`).
  bool sweep_both_subplace_modes = true;
  // Further illumination methods for the per-method tables (the configured
  // descriptor.illumination.method always runs, first). Each gets its own
  // descriptors, detection, sweep rows, timing and the retrieval rows
  // bubble_chi2 and bubble_pearson.
  std::vector<IlluminationMethod> methods;
};

// The thesis's settings for the adaptive-gamma runs (the original ROS code's
// launch file for the Freiburg site: τ_w 3, τ_n 3, τ_κ 0.8, τ_κHue 0.5, τ_μ 0.2, τ_σ 0.001,
// τ_p 15; τ_r 1.8 of Table 2.3; f = 466 px at 640).
EvaluationConfig ThesisConfig();
// Every core default as it is.
EvaluationConfig DefaultConfig();

struct RetrievalRow {
  // "gradient_pearson", "bubble_chi2", "bubble_pearson", "thumbnail", "orb",
  // bubble_z_*; a sequence row appends "+seq<k>".
  std::string method;
  std::string query;      // revisit traversal name
  std::string reference;  // first learn traversal name
  RetrievalMetrics metrics;
  // The illumination method of the bubble rows ("" for the baselines).
  std::string illumination;
  int sequence_length = 1;  // band length k of a sequence row, 1 otherwise
};

// One replay of the place memory.
struct PlaceRun {
  std::string illumination;
  bool subplaces = true;
  double tau_r = 0.0;
  PlaceMetrics overall;                   // all revisits
  std::vector<PlaceMetrics> per_revisit;  // in revisit order
  std::vector<TraversalCounts> counts;    // every traversal
  LocalisationMetrics localisation;       // all revisits
};

// A reference system (reference_systems.h) scored like the pipeline.
struct ReferenceRow {
  std::string name;        // "one place per traversal", "fixed segments of N frames"
  int segment_frames = 0;  // N; 0 for one place per traversal
  PlaceMetrics places;
  LocalisationMetrics localisation;
};

struct DetectionRow {
  std::string illumination;
  std::string traversal;
  PlaceDetectionMetrics metrics;
};

// Times measured during the run, in milliseconds.
struct TimingRow {
  std::string illumination;
  int frames = 0;
  double descriptor_ms_mean = 0.0, descriptor_ms_p50 = 0.0;  // per frame
  double detector_ms_mean = 0.0, detector_ms_p50 = 0.0;      // per frame (Push)
  int places = 0;
  double memory_ms_mean = 0.0, memory_ms_p50 = 0.0;  // per place (Learn/Observe)
  // (all Push + all Learn/Observe time) / frames.
  double decision_ms_per_frame = 0.0;
};

struct EvaluationReport {
  // The configured pipeline.
  std::string illumination;
  double tau_r = 0.0;
  bool subplaces = true;
  PlaceMetrics places;  // all revisits
  std::vector<PlaceMetrics> places_per_revisit;
  std::vector<TraversalCounts> counts;         // every traversal (Table 2.3)
  std::vector<PlaceDecisionRecord> decisions;  // every detected place, all traversals
  LocalisationMetrics localisation;            // all revisits
  std::vector<LocalisationMetrics> localisation_per_revisit;
  // The configured method's descriptors through the reference systems.
  std::vector<ReferenceRow> references;
  // The configured method's first row is the headline (gradient_pearson
  // under the map defaults, bubble_chi2 under the thesis preset).
  std::vector<RetrievalRow> retrieval;
  // Tables: method × subplace mode × τ_r; per method (configured τ_r and
  // subplace mode, i.e. Table 2.3 per method); detection per method and
  // labelled traversal; timing per method.
  std::vector<PlaceRun> sweep;
  std::vector<PlaceRun> by_method;
  std::vector<DetectionRow> detection;
  std::vector<TimingRow> timing;
  std::vector<std::string> learn_names, revisit_names;
  int tolerance = 0;
  int max_fine_place_frames = 0;
  bool places_evaluated = true;  // false for retrieval-only runs
};

// Runs the whole evaluation. `ground_truth` uses the order learn traversals
// then revisit traversals. Errors: INVALID_ARGUMENT for empty inputs or bad
// options, or an undecodable frame (naming traversal and frame).
// `cache` (optional) keeps each traversal's descriptors per illumination
// method across calls (traversal_features.h); without one they are computed
// here and dropped at the end.
absl::StatusOr<EvaluationReport> RunEvaluation(const std::vector<Traversal>& learn,
                                               const std::vector<Traversal>& revisit,
                                               const CorrespondenceTable& ground_truth,
                                               const EvaluationConfig& config,
                                               FeatureCache* cache = nullptr);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_EVALUATION_H_
