// Frame-level retrieval metrics for visual place recognition: Recall@K and
// the area under the precision-recall curve, from a query x reference
// distance matrix and a ground truth of which references match each query.
//
// Conventions (written down so every table means the same thing):
//   * Distances: lower is more similar. Similarity scores (e.g. ORB match
//     counts) are negated first (SimilarityToDistance). NaN counts as +inf.
//     Ties are broken towards the lower reference index.
//   * Recall@K: over the queries that have at least one true match, the
//     fraction whose K nearest references contain a true match.
//   * AUC-PR (VPR-Bench style): every query retrieves its single best
//     reference, with that distance as its score. Sweeping a threshold t over
//     the distinct scores (ascending), the queries with score <= t are
//     "retrieved": precision = correct retrieved / retrieved, recall =
//     correct retrieved / queries that have a true match. A query without a
//     true match that is retrieved is a false positive. The area is the
//     trapezoidal rule over recall, from recall 0 (taken at the first point's
//     precision) through every point.
//
// Plain functions and value types; thread-compatible.
#ifndef TOPOS_BENCH_LIB_RETRIEVAL_METRICS_H_
#define TOPOS_BENCH_LIB_RETRIEVAL_METRICS_H_

#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "opencv2/core.hpp"

namespace topos::bench {

// Which references count as a correct match for each query.
class RetrievalGroundTruth {
 public:
  // Query i matches reference j iff |i - j| <= tolerance (the traversals
  // are aligned frame by frame, as GardensPoint's are).
  static absl::StatusOr<RetrievalGroundTruth> ByIndex(int query_count, int reference_count,
                                                      int tolerance);

  // `counterparts` lists (query, reference) pairs; query q matches reference
  // j iff some listed (q, r) has |j - r| <= tolerance. Queries not listed
  // have no true match.
  static absl::StatusOr<RetrievalGroundTruth> FromCorrespondences(
      int query_count, int reference_count, const std::vector<std::pair<int, int>>& counterparts,
      int tolerance);

  int query_count() const { return static_cast<int>(intervals_.size()); }
  int reference_count() const { return reference_count_; }
  bool IsMatch(int query, int reference) const;
  bool HasMatch(int query) const { return !intervals_[query].empty(); }
  int QueriesWithMatch() const;

 private:
  RetrievalGroundTruth(int reference_count, std::vector<std::vector<std::pair<int, int>>> intervals)
      : reference_count_(reference_count), intervals_(std::move(intervals)) {}

  int reference_count_ = 0;
  // Per query: inclusive [first, last] reference ranges that match.
  std::vector<std::vector<std::pair<int, int>>> intervals_;
};

struct PrecisionRecallPoint {
  double threshold;  // the distance threshold of this point
  double precision;
  double recall;
};

struct RetrievalMetrics {
  int queries = 0;
  int queries_with_match = 0;
  double recall_at_1 = 0.0;
  double recall_at_5 = 0.0;
  double auc_pr = 0.0;
  // One point per distinct best-match distance, by increasing threshold.
  std::vector<PrecisionRecallPoint> pr_curve;
  // Per query: the best reference (lowest distance).
  std::vector<int> best_reference;
};

// `distances`: CV_32FC1 or CV_64FC1, query_count x reference_count of the
// ground truth. INVALID_ARGUMENT for an empty or mistyped matrix, a size
// mismatch, or a ground truth in which no query has a match.
absl::StatusOr<RetrievalMetrics> EvaluateRetrieval(const cv::Mat& distances,
                                                   const RetrievalGroundTruth& truth);

// Recall@K alone, for any K >= 1 (same conventions).
absl::StatusOr<double> RecallAtK(const cv::Mat& distances, const RetrievalGroundTruth& truth,
                                 int k);

// -similarity as CV_32FC1, so similarity matrices can be evaluated too.
cv::Mat SimilarityToDistance(const cv::Mat& similarity);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_RETRIEVAL_METRICS_H_
