#include "bench/lib/evaluation.h"

#include <fstream>
#include <string>
#include <vector>

#include "bench/lib/evaluation_report.h"
#include "gtest/gtest.h"
#include "tests/bench/panorama_case.h"
#include "tests/support/test_data.h"

namespace topos::bench {
namespace {

// The hand-made case (tests/bench/panorama_case.h) whose every figure can be
// worked out on paper. The detector cuts exactly at the black runs:
//   learn:   A 0-19 | black 20-24 | B 25-44 | black 45-49 | C 50-69
//   revisit: A 0-19 | black 20-24 | C 25-44 | black 45-49 | B 50-69
// The revisit frames are byte-identical to the learn frames of the same
// panorama and pan, and the ground truth is by index (+-2), so:
//   * place level: three revisit places, each with a counterpart (the learn
//     frames of the same indices are held by B, C). A is recognised as A:
//     true. C is recognised as C, but its ground-truth counterparts are
//     B's frames: false. Likewise B: false. Precision 1/3, recall 1/3.
//   * frame level (bubble chi2, thumbnail): every revisit frame's exact
//     duplicate is at distance 0. A's frames 0-19 find themselves: 20 hits.
//     The black frames all tie at 0 with every black learn frame, and ties go
//     to the lowest index, learn frame 20: revisit 20, 21, 22 are within +-2
//     (3 hits), 23, 24, 45-49 are not. C and B frames find the other
//     panorama's indices: misses. Recall@1 = 23/70.

EvaluationConfig TestConfig() {
  EvaluationConfig config = ThesisConfig();
  // Identical frames give rho = 1 but the nu = 0.9 SVMs accept few of them,
  // so g stays below the thesis's 1.8; 1.0 lets the case recognise.
  config.memory.recognition_threshold = 1.0;
  config.baselines = {"thumbnail"};
  config.tolerance = 2;
  return config;
}

TEST(EvaluationTest, HandComputedSyntheticCase) {
  const PanoramaCase k = MakePanoramaCase(/*place_labels=*/false);
  const CorrespondenceTable gt = CorrespondenceTable::ByIndex({70, 70});
  auto report = RunEvaluation(k.learn, k.revisit, gt, TestConfig());
  ASSERT_TRUE(report.ok()) << report.status();

  // The learn traversal gives three places, the revisit three decisions.
  int learned = 0;
  for (const PlaceDecisionRecord& d : report->decisions) learned += d.traversal == 0 ? 1 : 0;
  EXPECT_EQ(learned, 3);
  const PlaceMetrics& m = report->places;
  EXPECT_EQ(m.revisit_places, 3);
  EXPECT_EQ(m.with_counterpart, 3);
  EXPECT_EQ(m.recognitions, 3);
  EXPECT_EQ(m.true_recognitions, 1);
  EXPECT_EQ(m.false_recognitions, 2);
  EXPECT_DOUBLE_EQ(m.precision, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(m.recall, 1.0 / 3.0);
  EXPECT_EQ(m.learned_places, 3);  // every revisit place merged

  ASSERT_EQ(report->retrieval.size(), 3u);  // bubble_chi2, bubble_pearson, thumbnail
  for (const RetrievalRow& r : report->retrieval) {
    EXPECT_EQ(r.metrics.queries_with_match, 70) << r.method;
    if (r.method == "bubble_pearson") continue;  // 1 - rho of duplicates is only ~0
    EXPECT_DOUBLE_EQ(r.metrics.recall_at_1, 23.0 / 70.0) << r.method;
  }
  EXPECT_EQ(report->retrieval[0].method, "bubble_chi2");

  // Localisation (localisation_metrics.h). Held learn frames: 0-19, 25-44,
  // 50-69, so revisit frames 22 and 47 have no counterpart within ±2: 68
  // do. Localised: the 60 frames of the three recognised places; correct:
  // A's 20 (C's frames 25-44 are localised in learn 50-69, B's 50-69 in
  // learn 25-44: never within ±2). Six places of 20 frames in 140 frames.
  const LocalisationMetrics& l = report->localisation;
  EXPECT_EQ(l.revisit_frames, 70);
  EXPECT_EQ(l.with_counterpart, 68);
  EXPECT_EQ(l.localised, 60);
  EXPECT_EQ(l.correct, 20);
  EXPECT_EQ(l.fine_correct, 20);
  EXPECT_DOUBLE_EQ(l.precision, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(l.recall, 20.0 / 68.0);
  EXPECT_EQ(l.granularity.places, 6);
  EXPECT_DOUBLE_EQ(l.granularity.places_per_100_frames, 600.0 / 140.0);
  EXPECT_DOUBLE_EQ(l.granularity.median_frames_per_place, 20.0);

  // The references: one place per traversal wins the place-level rule and
  // the unbounded localisation (every revisit frame's counterpart is in the
  // one learned place) but localises nothing finely (70 > 50 frames); fixed
  // segments of 10 frames are 14 places in 140 frames.
  ASSERT_EQ(report->references.size(), 2u);
  const ReferenceRow& one = report->references[0];
  EXPECT_EQ(one.segment_frames, 0);
  EXPECT_DOUBLE_EQ(one.places.precision, 1.0);
  EXPECT_DOUBLE_EQ(one.places.recall, 1.0);
  EXPECT_DOUBLE_EQ(one.localisation.precision, 1.0);
  EXPECT_DOUBLE_EQ(one.localisation.recall, 1.0);
  EXPECT_DOUBLE_EQ(one.localisation.fine_recall, 0.0);
  EXPECT_DOUBLE_EQ(one.localisation.granularity.places_per_100_frames, 200.0 / 140.0);
  const ReferenceRow& segments = report->references[1];
  EXPECT_EQ(segments.segment_frames, 10);
  EXPECT_DOUBLE_EQ(segments.localisation.granularity.places_per_100_frames, 10.0);
  EXPECT_EQ(segments.localisation.localised, 70);     // it never declines
  EXPECT_GE(segments.localisation.fine_correct, 20);  // A's segments are A's

  const std::string json = ReportToJson(*report);
  EXPECT_EQ(json.find("{\n  \"precision\": 0.333333,\n  \"recall\": 0.333333,\n  "
                      "\"localisation_precision\": 0.333333,\n  "
                      "\"localisation_recall\": 0.294118,\n"),
            0u)
      << json.substr(0, 400);
  EXPECT_NE(json.find("\"places_per_100_frames\": 4.28571,"), std::string::npos);
  EXPECT_NE(json.find("\"recall_at_1\": 0.328571,\n  \"recall_at_1_row\": \"bubble_chi2\","),
            std::string::npos);
  const std::string md = ReportToMarkdown(*report);
  EXPECT_NE(md.find("| 3 | 3 | 3 | 1 | 2 | 0.333 | 0.333 | 3 |"), std::string::npos) << md;
}

TEST(EvaluationTest, CountsMissesWhenNothingIsRecognised) {
  // With tau_r above the largest possible g (2), every revisit place is
  // learned as new: no recognition, recall 0, the map doubles.
  const PanoramaCase k = MakePanoramaCase(/*place_labels=*/false);
  EvaluationConfig config = TestConfig();
  config.memory.recognition_threshold = 2.5;
  config.baselines.clear();
  auto report = RunEvaluation(k.learn, k.revisit, CorrespondenceTable::ByIndex({70, 70}), config);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->places.revisit_places, 3);
  EXPECT_EQ(report->places.with_counterpart, 3);
  EXPECT_EQ(report->places.recognitions, 0);
  EXPECT_DOUBLE_EQ(report->places.recall, 0.0);
  EXPECT_EQ(report->places.learned_places, 6);
}

TEST(EvaluationTest, CorrespondenceCsvByFileName) {
  testing::ScratchDir scratch;
  std::vector<Traversal> traversals(2);
  traversals[0].name = "day";
  traversals[1].name = "night";
  for (int i = 0; i < 3; ++i) {
    traversals[0].frame_paths.push_back(
        (scratch.path() / "day" / ("d" + std::to_string(i) + ".png")).string());
    traversals[1].frame_paths.push_back(
        (scratch.path() / "night" / ("n" + std::to_string(i) + ".png")).string());
  }
  auto table = CorrespondenceTable::FromCsv(
      "index,day,night\n0,day/d0.png,night/n2.png\n1,day/d1.png,night/n1.png\n", traversals);
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_EQ(table->Counterparts(0, 0, 1, 0), (std::vector<int>{2}));
  EXPECT_EQ(table->Counterparts(1, 2, 0, 1), (std::vector<int>{0, 1}));
  EXPECT_TRUE(table->Counterparts(0, 2, 1, 0).empty());
  EXPECT_EQ(table->Pairs(1, 0), (std::vector<std::pair<int, int>>{{2, 0}, {1, 1}}));

  auto unknown = CorrespondenceTable::FromCsv("day,night\nd0.png,n9.png\n", traversals);
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("line 2"), std::string::npos);
  EXPECT_FALSE(CorrespondenceTable::FromCsv("a,b\n1,2\n", traversals).ok());
  EXPECT_FALSE(CorrespondenceTable::FromCsv("day,night\n1\n", traversals).ok());
}

TEST(EvaluationTest, RejectsBadInput) {
  const PanoramaCase k = MakePanoramaCase(/*place_labels=*/false);
  const CorrespondenceTable gt = CorrespondenceTable::ByIndex({70, 70});
  EXPECT_FALSE(RunEvaluation({}, k.revisit, gt, TestConfig()).ok());
  EXPECT_FALSE(RunEvaluation(k.learn, {}, gt, TestConfig()).ok());
  EvaluationConfig bad = TestConfig();
  bad.baselines = {"sift"};
  EXPECT_NE(RunEvaluation(k.learn, k.revisit, gt, bad).status().message().find("sift"),
            std::string::npos);
  testing::ScratchDir scratch;
  EXPECT_FALSE(LoadTraversal((scratch.path() / "missing").string()).ok());
  EXPECT_FALSE(LoadTraversal(scratch.path().string()).ok());  // no image
  std::ofstream(scratch.path() / "broken.png") << "not a png";
  auto t = LoadTraversal(scratch.path().string());
  ASSERT_TRUE(t.ok());
  auto report = RunEvaluation({*t}, {*t}, CorrespondenceTable::ByIndex({1, 1}), TestConfig());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(report.status().message().find("cannot decode"), std::string::npos);
}

}  // namespace
}  // namespace topos::bench
