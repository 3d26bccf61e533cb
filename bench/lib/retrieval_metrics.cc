#include "bench/lib/retrieval_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "absl/strings/str_cat.h"

namespace topos::bench {
namespace {

absl::Status CheckCounts(int query_count, int reference_count, int tolerance) {
  if (query_count < 1) {
    return absl::InvalidArgumentError(absl::StrCat("query_count must be >= 1, got ", query_count));
  }
  if (reference_count < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("reference_count must be >= 1, got ", reference_count));
  }
  if (tolerance < 0) {
    return absl::InvalidArgumentError(absl::StrCat("tolerance must be >= 0, got ", tolerance));
  }
  return absl::OkStatus();
}

// Inclusive [r - tolerance, r + tolerance] clipped to the references.
std::pair<int, int> Window(int reference, int tolerance, int reference_count) {
  return {std::max(0, reference - tolerance), std::min(reference_count - 1, reference + tolerance)};
}

absl::StatusOr<cv::Mat> AsDoubles(const cv::Mat& distances, const RetrievalGroundTruth& truth) {
  if (distances.empty()) return absl::InvalidArgumentError("distance matrix is empty");
  if (distances.channels() != 1 || (distances.depth() != CV_32F && distances.depth() != CV_64F)) {
    return absl::InvalidArgumentError("distance matrix must be CV_32FC1 or CV_64FC1");
  }
  if (distances.rows != truth.query_count() || distances.cols != truth.reference_count()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "distance matrix is ", distances.rows, "x", distances.cols, " but the ground truth has ",
        truth.query_count(), " queries and ", truth.reference_count(), " references"));
  }
  if (truth.QueriesWithMatch() == 0) {
    return absl::InvalidArgumentError("ground truth: no query has a true match");
  }
  cv::Mat out;
  distances.convertTo(out, CV_64F);
  // NaN never wins: it sorts as +inf.
  for (int r = 0; r < out.rows; ++r) {
    double* row = out.ptr<double>(r);
    for (int c = 0; c < out.cols; ++c) {
      if (std::isnan(row[c])) row[c] = std::numeric_limits<double>::infinity();
    }
  }
  return out;
}

// Reference indices of one row, nearest first (ties: lower index first).
std::vector<int> RankRow(const double* row, int cols, int keep) {
  std::vector<int> order(cols);
  std::iota(order.begin(), order.end(), 0);
  keep = std::min(keep, cols);
  std::partial_sort(order.begin(), order.begin() + keep, order.end(),
                    [row](int a, int b) { return row[a] < row[b] || (row[a] == row[b] && a < b); });
  order.resize(keep);
  return order;
}

double RecallAtKOfDoubles(const cv::Mat& d, const RetrievalGroundTruth& truth, int k) {
  int hits = 0;
  for (int q = 0; q < d.rows; ++q) {
    if (!truth.HasMatch(q)) continue;
    for (int r : RankRow(d.ptr<double>(q), d.cols, k)) {
      if (truth.IsMatch(q, r)) {
        ++hits;
        break;
      }
    }
  }
  return static_cast<double>(hits) / truth.QueriesWithMatch();
}

}  // namespace

absl::StatusOr<RetrievalGroundTruth> RetrievalGroundTruth::ByIndex(int query_count,
                                                                   int reference_count,
                                                                   int tolerance) {
  if (absl::Status s = CheckCounts(query_count, reference_count, tolerance); !s.ok()) return s;
  std::vector<std::vector<std::pair<int, int>>> intervals(query_count);
  for (int q = 0; q < query_count; ++q) {
    if (q - tolerance <= reference_count - 1) {
      intervals[q].push_back(Window(q, tolerance, reference_count));
    }
  }
  return RetrievalGroundTruth(reference_count, std::move(intervals));
}

absl::StatusOr<RetrievalGroundTruth> RetrievalGroundTruth::FromCorrespondences(
    int query_count, int reference_count, const std::vector<std::pair<int, int>>& counterparts,
    int tolerance) {
  if (absl::Status s = CheckCounts(query_count, reference_count, tolerance); !s.ok()) return s;
  std::vector<std::vector<std::pair<int, int>>> intervals(query_count);
  for (const auto& [q, r] : counterparts) {
    if (q < 0 || q >= query_count) {
      return absl::InvalidArgumentError(
          absl::StrCat("correspondence query index ", q, " outside [0, ", query_count, ")"));
    }
    if (r < 0 || r >= reference_count) {
      return absl::InvalidArgumentError(absl::StrCat("correspondence reference index ", r,
                                                     " outside [0, ", reference_count, ")"));
    }
    intervals[q].push_back(Window(r, tolerance, reference_count));
  }
  return RetrievalGroundTruth(reference_count, std::move(intervals));
}

bool RetrievalGroundTruth::IsMatch(int query, int reference) const {
  for (const auto& [first, last] : intervals_[query]) {
    if (reference >= first && reference <= last) return true;
  }
  return false;
}

int RetrievalGroundTruth::QueriesWithMatch() const {
  return static_cast<int>(std::count_if(intervals_.begin(), intervals_.end(),
                                        [](const auto& v) { return !v.empty(); }));
}

absl::StatusOr<double> RecallAtK(const cv::Mat& distances, const RetrievalGroundTruth& truth,
                                 int k) {
  if (k < 1) return absl::InvalidArgumentError(absl::StrCat("k must be >= 1, got ", k));
  absl::StatusOr<cv::Mat> d = AsDoubles(distances, truth);
  if (!d.ok()) return d.status();
  return RecallAtKOfDoubles(*d, truth, k);
}

absl::StatusOr<RetrievalMetrics> EvaluateRetrieval(const cv::Mat& distances,
                                                   const RetrievalGroundTruth& truth) {
  absl::StatusOr<cv::Mat> converted = AsDoubles(distances, truth);
  if (!converted.ok()) return converted.status();
  const cv::Mat& d = *converted;
  RetrievalMetrics m;
  m.queries = d.rows;
  m.queries_with_match = truth.QueriesWithMatch();
  m.recall_at_1 = RecallAtKOfDoubles(d, truth, 1);
  m.recall_at_5 = RecallAtKOfDoubles(d, truth, 5);

  // Best match per query and whether it is correct.
  std::vector<std::pair<double, bool>> scored;
  for (int q = 0; q < d.rows; ++q) {
    const int best = RankRow(d.ptr<double>(q), d.cols, 1).front();
    m.best_reference.push_back(best);
    scored.emplace_back(d.at<double>(q, best), truth.IsMatch(q, best));
  }
  std::sort(scored.begin(), scored.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  int retrieved = 0, correct = 0;
  for (size_t i = 0; i < scored.size(); ++i) {
    ++retrieved;
    correct += scored[i].second ? 1 : 0;
    // One point per distinct threshold: only after the last query of a tie.
    if (i + 1 < scored.size() && scored[i + 1].first == scored[i].first) continue;
    m.pr_curve.push_back({scored[i].first, static_cast<double>(correct) / retrieved,
                          static_cast<double>(correct) / m.queries_with_match});
  }
  double previous_recall = 0.0, previous_precision = m.pr_curve.front().precision;
  for (const PrecisionRecallPoint& p : m.pr_curve) {
    m.auc_pr += (p.recall - previous_recall) * (p.precision + previous_precision) / 2.0;
    previous_recall = p.recall;
    previous_precision = p.precision;
  }
  return m;
}

cv::Mat SimilarityToDistance(const cv::Mat& similarity) {
  cv::Mat out;
  similarity.convertTo(out, CV_32F, -1.0);
  return out;
}

}  // namespace topos::bench
