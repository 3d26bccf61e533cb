#include "bench/lib/retrieval_metrics.h"

#include <cmath>
#include <limits>
#include <vector>

#include "gtest/gtest.h"

namespace topos::bench {
namespace {

cv::Mat Matrix(int rows, int cols, std::vector<float> values) {
  return cv::Mat(rows, cols, CV_32F, values.data()).clone();
}

// 4 queries x 6 references, query i's counterpart is reference i.
//   q0: best r0 (0.1) correct
//   q1: best r0 (0.2) wrong; r1 is third (0.6), inside the top 5
//   q2: best r2 (0.3) correct
//   q3: best r3 (0.4) correct
cv::Mat FourQueries() {
  return Matrix(4, 6, {0.1f, 0.5f, 0.9f, 0.9f, 0.9f, 0.9f,  //
                       0.2f, 0.6f, 0.3f, 0.9f, 0.9f, 0.9f,  //
                       0.9f, 0.9f, 0.3f, 0.4f, 0.9f, 0.9f,  //
                       0.9f, 0.9f, 0.9f, 0.4f, 0.9f, 0.9f});
}

TEST(RetrievalMetricsTest, HandComputedExactTolerance) {
  auto truth = RetrievalGroundTruth::ByIndex(4, 6, /*tolerance=*/0);
  ASSERT_TRUE(truth.ok());
  auto m = EvaluateRetrieval(FourQueries(), *truth);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->queries, 4);
  EXPECT_EQ(m->queries_with_match, 4);
  EXPECT_DOUBLE_EQ(m->recall_at_1, 0.75);
  EXPECT_DOUBLE_EQ(m->recall_at_5, 1.0);
  EXPECT_EQ(m->best_reference, (std::vector<int>{0, 0, 2, 3}));
  // Scores ascending: 0.1 ok, 0.2 wrong, 0.3 ok, 0.4 ok -> (R, P) points
  // (1/4, 1), (1/4, 1/2), (2/4, 2/3), (3/4, 3/4); from (0, 1):
  // 1/4 * 1 + 0 + 1/4 * (1/2 + 2/3) / 2 + 1/4 * (2/3 + 3/4) / 2 = 55/96.
  ASSERT_EQ(m->pr_curve.size(), 4u);
  EXPECT_DOUBLE_EQ(m->pr_curve[1].precision, 0.5);
  EXPECT_DOUBLE_EQ(m->pr_curve[3].recall, 0.75);
  EXPECT_NEAR(m->auc_pr, 55.0 / 96.0, 1e-12);
  auto r3 = RecallAtK(FourQueries(), *truth, 3);
  ASSERT_TRUE(r3.ok());
  EXPECT_DOUBLE_EQ(*r3, 1.0);
  auto r2 = RecallAtK(FourQueries(), *truth, 2);
  EXPECT_DOUBLE_EQ(*r2, 0.75);  // q1's counterpart is third
}

TEST(RetrievalMetricsTest, ToleranceTurnsNearMissIntoHit) {
  auto truth = RetrievalGroundTruth::ByIndex(4, 6, /*tolerance=*/1);
  ASSERT_TRUE(truth.ok());
  EXPECT_TRUE(truth->IsMatch(1, 0));
  EXPECT_TRUE(truth->IsMatch(1, 2));
  EXPECT_FALSE(truth->IsMatch(1, 3));
  auto m = EvaluateRetrieval(FourQueries(), *truth);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->recall_at_1, 1.0);
  EXPECT_DOUBLE_EQ(m->auc_pr, 1.0);
}

TEST(RetrievalMetricsTest, QueriesWithoutCounterpartAreFalsePositivesOnly) {
  // q1 has no counterpart: it does not count in recall, but retrieving it
  // costs precision.
  auto truth = RetrievalGroundTruth::FromCorrespondences(3, 3, {{0, 0}, {2, 2}}, 0);
  ASSERT_TRUE(truth.ok());
  EXPECT_FALSE(truth->HasMatch(1));
  EXPECT_EQ(truth->QueriesWithMatch(), 2);
  const cv::Mat d = Matrix(3, 3,
                           {0.1f, 0.5f, 0.5f,  //
                            0.5f, 0.2f, 0.5f,  //
                            0.5f, 0.5f, 0.3f});
  auto m = EvaluateRetrieval(d, *truth);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->recall_at_1, 1.0);
  // (R, P): (1/2, 1), (1/2, 1/2), (1, 2/3) -> 1/2 + 0 + 1/2 * (1/2 + 2/3) / 2 = 19/24.
  EXPECT_NEAR(m->auc_pr, 19.0 / 24.0, 1e-12);
}

TEST(RetrievalMetricsTest, TiedScoresMakeOnePoint) {
  auto truth = RetrievalGroundTruth::ByIndex(2, 2, 0);
  ASSERT_TRUE(truth.ok());
  // Both best scores are 0.5; q1's best is r0 (the tie 0.5 / 0.5 goes to the
  // lower index), which is wrong.
  const cv::Mat d = Matrix(2, 2, {0.5f, 0.7f, 0.5f, 0.5f});
  auto m = EvaluateRetrieval(d, *truth);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->best_reference, (std::vector<int>{0, 0}));
  ASSERT_EQ(m->pr_curve.size(), 1u);
  EXPECT_DOUBLE_EQ(m->pr_curve[0].precision, 0.5);
  EXPECT_DOUBLE_EQ(m->pr_curve[0].recall, 0.5);
  EXPECT_DOUBLE_EQ(m->auc_pr, 0.25);  // from (0, 1/2) to (1/2, 1/2)
}

TEST(RetrievalMetricsTest, SimilarityIsNegatedAndNanNeverWins) {
  auto truth = RetrievalGroundTruth::ByIndex(2, 3, 0);
  ASSERT_TRUE(truth.ok());
  const cv::Mat similarity = Matrix(2, 3, {9, 1, 2, 3, 8, 1});
  auto m = EvaluateRetrieval(SimilarityToDistance(similarity), *truth);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->recall_at_1, 1.0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const cv::Mat d = Matrix(2, 3, {nan, 0.5f, 0.6f, 0.9f, 0.1f, nan});
  m = EvaluateRetrieval(d, *truth);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->best_reference, (std::vector<int>{1, 1}));
  EXPECT_DOUBLE_EQ(m->recall_at_1, 0.5);
}

TEST(RetrievalMetricsTest, ByIndexClipsAtTheEnds) {
  auto truth = RetrievalGroundTruth::ByIndex(6, 3, 2);
  ASSERT_TRUE(truth.ok());
  EXPECT_TRUE(truth->IsMatch(0, 2));
  EXPECT_TRUE(truth->IsMatch(4, 2));
  EXPECT_FALSE(truth->HasMatch(5));  // 5 - 2 > last reference
  EXPECT_EQ(truth->QueriesWithMatch(), 5);
}

TEST(RetrievalMetricsTest, RejectsBadInput) {
  auto truth = RetrievalGroundTruth::ByIndex(4, 6, 0);
  ASSERT_TRUE(truth.ok());
  EXPECT_EQ(EvaluateRetrieval(cv::Mat(), *truth).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(EvaluateRetrieval(cv::Mat::zeros(3, 6, CV_32F), *truth).ok());
  EXPECT_FALSE(EvaluateRetrieval(cv::Mat::zeros(4, 6, CV_8U), *truth).ok());
  EXPECT_FALSE(RecallAtK(FourQueries(), *truth, 0).ok());
  EXPECT_FALSE(RetrievalGroundTruth::ByIndex(0, 6, 0).ok());
  EXPECT_FALSE(RetrievalGroundTruth::ByIndex(4, 6, -1).ok());
  EXPECT_FALSE(RetrievalGroundTruth::FromCorrespondences(2, 2, {{2, 0}}, 0).ok());
  EXPECT_FALSE(RetrievalGroundTruth::FromCorrespondences(2, 2, {{0, -1}}, 0).ok());
  auto none = RetrievalGroundTruth::FromCorrespondences(2, 2, {}, 0);
  ASSERT_TRUE(none.ok());
  auto m = EvaluateRetrieval(cv::Mat::zeros(2, 2, CV_32F), *none);
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(m.status().message().find("no query"), std::string::npos);
}

}  // namespace
}  // namespace topos::bench
