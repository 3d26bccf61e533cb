// The opt-in standardised-descriptor retrieval rows of RunEvaluation
// (EvaluationConfig::zscore_rows).
#include <set>
#include <string>
#include <vector>

#include "bench/lib/evaluation.h"
#include "gtest/gtest.h"
#include "opencv2/imgproc.hpp"

namespace topos::bench {
namespace {

// 30 distinct 320 x 240 crops of a smooth random panorama (8 px pan apart).
std::vector<cv::Mat> PanFrames(int seed) {
  cv::Mat pano(240, 320 + 30 * 8, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(pano, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(pano, pano, cv::Size(0, 0), 6.0);
  cv::normalize(pano, pano, 30, 230, cv::NORM_MINMAX);
  std::vector<cv::Mat> frames;
  for (int j = 0; j < 30; ++j) frames.push_back(pano(cv::Rect(8 * j, 0, 320, 240)).clone());
  return frames;
}

const std::vector<std::string> kZRows = {
    "bubble_z_l2",   "bubble_z_cos",        "bubble_z_cos_nohue",       "bubble_z_cos_nohue_nodc",
    "bubble_zt_cos", "bubble_zt_cos_nohue", "bubble_zt_cos_nohue_nodc", "bubble_zb_cos_nohue"};

absl::StatusOr<EvaluationReport> RunOnDuplicates(bool zscore_rows,
                                                 std::vector<std::string> baselines) {
  std::vector<Traversal> learn(1), revisit(1);
  learn[0].name = "learn";
  revisit[0].name = "revisit";
  learn[0].frames = PanFrames(5);
  revisit[0].frames = PanFrames(5);  // byte-identical: every query's duplicate exists
  EvaluationConfig config = DefaultConfig();
  config.places = false;
  config.baselines = std::move(baselines);
  config.zscore_rows = zscore_rows;
  return RunEvaluation(learn, revisit, CorrespondenceTable::ByIndex({30, 30}), config);
}

TEST(EvaluationZScoreTest, RowsOnlyWhenAskedAndDuplicatesAreFound) {
  auto plain = RunOnDuplicates(false, {});
  ASSERT_TRUE(plain.ok()) << plain.status();
  for (const RetrievalRow& row : plain->retrieval) {
    EXPECT_EQ(row.method.find("bubble_z"), std::string::npos) << row.method;
  }

  auto report = RunOnDuplicates(true, {"thumbnail"});
  ASSERT_TRUE(report.ok()) << report.status();
  std::set<std::string> seen;
  for (const RetrievalRow& row : report->retrieval) {
    seen.insert(row.method);
    if (row.method.rfind("bubble_z", 0) == 0) {
      // Each query's byte-identical duplicate is at distance 0 (the query
      // statistics equal the reference ones, so the per-traversal rows too).
      EXPECT_DOUBLE_EQ(row.metrics.recall_at_1, 1.0) << row.method;
    }
  }
  for (const std::string& name : kZRows) EXPECT_TRUE(seen.count(name)) << name;
  EXPECT_TRUE(seen.count("bubble_z_nohue+thumbnail"));
  EXPECT_TRUE(seen.count("bubble_zt_nohue+thumbnail"));

  auto without_thumbnail = RunOnDuplicates(true, {});
  ASSERT_TRUE(without_thumbnail.ok());
  for (const RetrievalRow& row : without_thumbnail->retrieval) {
    EXPECT_EQ(row.method.find("+thumbnail"), std::string::npos) << row.method;
  }
}

}  // namespace
}  // namespace topos::bench
