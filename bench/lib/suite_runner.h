// Runs an evaluation suite (suite.h) in one process: every selected pair
// through RunEvaluation with one configuration, descriptors shared across
// pairs through one FeatureCache (a traversal that several pairs use is
// described once per illumination method, and not at all when the cache
// folder already holds it), then the pairs of each group pooled into one
// table: counts summed, ratios recomputed from the sums (place level,
// localisation, retrieval R@1 / R@5 as hits over queries), granularity over
// all the group's places.
//
// A sweep runs the same suite once per value of one detector / memory
// setting (SetSweepParameter names them); descriptors do not depend on
// those, so only the first value describes frames.
//
// Thread-safety: plain functions; RunSuite uses `cache` alone.
#ifndef TOPOS_BENCH_LIB_SUITE_RUNNER_H_
#define TOPOS_BENCH_LIB_SUITE_RUNNER_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/lib/evaluation.h"
#include "bench/lib/evaluation_report.h"
#include "bench/lib/suite.h"
#include "bench/lib/traversal_features.h"

namespace topos::bench {

struct PairOutcome {
  SuitePair pair;
  EvaluationReport report;
};

// Retrieval pooled over a group: one row per method (and illumination).
struct PooledRetrieval {
  std::string method;
  int sequence_length = 1;
  int queries_with_match = 0;
  int hits_at_1 = 0;
  int hits_at_5 = 0;
  double recall_at_1 = 0.0;
  double recall_at_5 = 0.0;
};

struct PooledSystem {
  std::string name;  // the configured pipeline, or a reference system
  PlaceMetrics places;
  LocalisationMetrics localisation;
};

struct GroupOutcome {
  std::string group;
  SuiteSplit split = SuiteSplit::kValidation;
  int pairs = 0;
  PooledSystem system;
  std::vector<PooledSystem> references;  // in the reports' order
  std::vector<PooledRetrieval> retrieval;
  // Place detection against labels, pooled (labelled revisits only).
  int detected = 0, detected_correct = 0, ground_truth_places = 0, covered = 0;
};

struct SuiteOutcome {
  std::string configuration;  // what the run was called with, for titles
  std::vector<PairOutcome> pairs;
  std::vector<GroupOutcome> groups;  // in order of first appearance
};

// Runs `pairs` of `suite`. Folder traversals are read from `data_dir`.
// `progress` (optional) gets one line per finished pair. Errors name the
// pair.
absl::StatusOr<SuiteOutcome> RunSuite(const Suite& suite,
                                      const std::vector<const SuitePair*>& pairs,
                                      const EvaluationConfig& config, const std::string& data_dir,
                                      FeatureCache* cache,
                                      void (*progress)(const std::string&) = nullptr);

// Tables, in this order: "suite_summary" (per group, pooled: the pipeline
// and the references, the compact columns, with the pooled headline R@1 and
// its sequence row), "suite_pairs" (one row per pair and system: the
// pipeline and each reference), "suite_groups" (the same per group, pooled,
// all columns), and "suite_retrieval" (pooled retrieval per group and row).
std::vector<ReportTable> SuiteTables(const SuiteOutcome& outcome);

// Markdown: the summary; per group, a table of its pairs then its pooled
// rows (headed "fewer than 30 revisit places" when so); the pooled groups;
// the pooled retrieval.
std::string SuiteToMarkdown(const SuiteOutcome& outcome);

// Sets one setting by its sweep name: tau_kappa, tau_kappa_hue, tau_w,
// tau_n, tau_p, tau_mu, tau_sigma, segmentation (0 coherency, 1 view
// change), change_window, change_threshold, stream_mean_prior (detector);
// gamma, nu, tau_r, rule (0 tree walk, 1 best place), margin,
// sequence_margin, sequence_hops, path_threshold, path_length, path_vote,
// band_threshold, band_margin, band_fraction, min_votes, band_veto
// (0 off, 1 on), retrain_budget (-1 unlimited), column_shift (memory;
// shifts of the gradient block's 108-value columns).
// INVALID_ARGUMENT for another name or a value the setting cannot take.
absl::Status SetSweepParameter(const std::string& name, double value, EvaluationConfig* config);

// One row per value and group (and "all validation" etc. is left to the
// reader): parameter, value, group, split, pairs, the pooled place counts
// and ratios, localisation precision / recall / fine recall, places per 100
// frames, median frames per place.
absl::StatusOr<ReportTable> RunSweep(const Suite& suite, const std::vector<const SuitePair*>& pairs,
                                     const EvaluationConfig& config, const std::string& data_dir,
                                     FeatureCache* cache, const std::string& parameter,
                                     const std::vector<double>& values,
                                     void (*progress)(const std::string&) = nullptr);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_SUITE_RUNNER_H_
