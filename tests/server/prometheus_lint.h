// A checker for Prometheus text expositions (format 0.0.4), for the
// /metrics lint test: structure (HELP and TYPE per family, well-formed
// samples, complete cumulative histograms) and the naming conventions of
// prometheus.io/docs/practices/naming (a project prefix, `_total` on
// counters, base units on histograms, bounded label values).
//
// Plain functions; thread-safe.
#ifndef TOPOS_TESTS_SERVER_PROMETHEUS_LINT_H_
#define TOPOS_TESTS_SERVER_PROMETHEUS_LINT_H_

#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace topos::testing {

struct PrometheusSample {
  std::string name;  // e.g. topos_rpc_duration_seconds_bucket
  std::map<std::string, std::string> labels;
  double value = 0;
};

struct PrometheusFamily {
  std::string name;
  std::string type;  // counter, gauge, histogram, summary, untyped
  std::string help;
  std::vector<PrometheusSample> samples;
};

struct PrometheusLintOptions {
  // Every family's name must start with one of these...
  std::vector<std::string> required_prefixes = {"topos_"};
  // ...unless it starts with one of these (metrics of the libraries, e.g.
  // prometheus-cpp's exposer_*): structure is still checked, naming is not.
  std::vector<std::string> exempt_prefixes = {"exposer_", "process_"};
  // The labels a non-exempt family may carry, with their allowed values
  // (an empty set: any value, e.g. a build's version). Any other label is
  // reported as possibly unbounded (robot ids, map ids ...).
  std::map<std::string, std::set<std::string>> allowed_labels;
  // Histogram names must end in one of these base units.
  std::vector<std::string> histogram_units = {"_seconds", "_bytes"};
};

// Parses an exposition; INVALID_ARGUMENT naming the line for text that is
// not the format at all.
absl::StatusOr<std::map<std::string, PrometheusFamily>> ParsePrometheusText(
    const std::string& text);

// Every convention the exposition breaks, one message each; empty = clean.
std::vector<std::string> LintPrometheusText(const std::string& text,
                                            const PrometheusLintOptions& options);

// GET http://127.0.0.1:{port}{path} over a plain socket; the body, or
// UNAVAILABLE / a status naming the HTTP status. `content_type`, if given,
// receives the Content-Type header.
absl::StatusOr<std::string> HttpGet(int port, const std::string& path,
                                    std::string* content_type = nullptr);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SERVER_PROMETHEUS_LINT_H_
