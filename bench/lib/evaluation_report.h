// Renderings of an EvaluationReport (bench/lib/evaluation.h): one JSON
// document, Markdown tables, CSV tables, and precision-recall plots (PNG).
//
// Tables (same rows in Markdown and CSV; CSV file name in brackets):
//   places        the configured pipeline's place recognition, all revisits
//                 and per revisit traversal [places.csv]
//   counts        learned / recognised / detected per traversal and method,
//                 at the configured τ_r [counts.csv]
//   table_2_3     the same counts in the thesis's Table 2.3 layout: a row per
//                 method, "detected(first-time)", learned, "xT + yF" per
//                 traversal [table_2_3.csv]
//   detection     place detection precision/recall per method and labelled
//                 traversal [detection.csv]
//   tau_r         place recognition per method, subplace mode, τ_r and
//                 revisit traversal [tau_r.csv]
//   retrieval     frame retrieval R@1, R@5, AUC-PR [retrieval.csv]
//   timing        descriptor and decision time per frame / place [timing.csv]
// Plots: pr_<query>.png, one per revisit traversal, every retrieval row's
// precision-recall curve.
//
// Plain functions; thread-compatible.
#ifndef TOPOS_BENCH_LIB_EVALUATION_REPORT_H_
#define TOPOS_BENCH_LIB_EVALUATION_REPORT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "bench/lib/evaluation.h"

namespace topos::bench {

struct ReportTable {
  std::string name;   // file stem, e.g. "tau_r"
  std::string title;  // Markdown heading
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

// Every table of the report, in the order above (empty tables omitted).
std::vector<ReportTable> ReportTables(const EvaluationReport& report);

std::string TableToMarkdown(const ReportTable& table);
// RFC 4180: fields holding a comma, quote or newline are quoted.
std::string TableToCsv(const ReportTable& table);

// One JSON document: precision, recall, recall_at_1 first (the configured
// pipeline's place-level precision and recall over all revisits, frame-level
// Recall@1 of its bubble_chi2 on the first revisit; null when not
// evaluated), then the configuration, per-traversal counts, the detection,
// τ_r, per-method, timing and retrieval tables, and every decision.
std::string ReportToJson(const EvaluationReport& report);

// Markdown: every table with a heading, then the tolerance.
std::string ReportToMarkdown(const EvaluationReport& report);

// Writes report.md, report.json, one CSV per table and the PR plots into
// `dir` (created if missing). INVALID_ARGUMENT / INTERNAL naming the file
// that could not be written.
absl::Status WriteReportFiles(const EvaluationReport& report, const std::string& dir);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_EVALUATION_REPORT_H_
