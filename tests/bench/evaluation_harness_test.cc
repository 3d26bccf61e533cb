// The harness's new figures, each checked against values worked out by hand:
// place-detection precision/recall from labels, the recognition counting
// rule on constructed decisions, the per-tau_r / per-method tables on a
// short synthetic sequence, and the precision-recall plot of a tiny
// distance matrix.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "bench/lib/evaluation.h"
#include "bench/lib/evaluation_report.h"
#include "bench/lib/place_detection_metrics.h"
#include "bench/lib/place_replay.h"
#include "bench/lib/pr_plot.h"
#include "bench/lib/retrieval_metrics.h"
#include "bench/lib/server_replay.h"
#include "bench/lib/synthetic_site.h"
#include "core/map_config.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "server/topos_server.h"
#include "tests/bench/panorama_case.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"

namespace topos::bench {
namespace {

std::vector<int> Range(int first, int last) {
  std::vector<int> v;
  for (int i = first; i <= last; ++i) v.push_back(i);
  return v;
}

// Frames 0-9 room_0 | 10-13 corridor | 14-23 room_1 | 24-25 unlabelled |
// 26-31 room_0 again (a second ground-truth place: a new run).
std::vector<std::string> Labels() {
  std::vector<std::string> l;
  for (int i = 0; i < 10; ++i) l.push_back("room_0");
  for (int i = 0; i < 4; ++i) l.push_back("corridor");
  for (int i = 0; i < 10; ++i) l.push_back("room_1");
  for (int i = 0; i < 2; ++i) l.push_back("");
  for (int i = 0; i < 6; ++i) l.push_back("room_0");
  return l;
}

TEST(PlaceDetectionMetricsTest, GroundTruthPlacesAreMaximalRuns) {
  const std::vector<GroundTruthPlace> g = GroundTruthPlaces(Labels());
  ASSERT_EQ(g.size(), 4u);
  EXPECT_EQ(g[0].label, "room_0");
  EXPECT_EQ(g[0].first, 0);
  EXPECT_EQ(g[0].last, 9);
  EXPECT_EQ(g[1].size(), 4);
  EXPECT_EQ(g[2].first, 14);
  EXPECT_EQ(g[3].label, "room_0");
  EXPECT_EQ(g[3].first, 26);
  EXPECT_EQ(g[3].size(), 6);
}

TEST(PlaceDetectionMetricsTest, CoverageAndExtentBoundaries) {
  const GroundTruthPlace corridor{"corridor", 10, 13};
  EXPECT_TRUE(IsCorrectDetection(Range(10, 17), corridor));   // 4/4 covered, 8 <= 2 x 4
  EXPECT_FALSE(IsCorrectDetection(Range(10, 18), corridor));  // 9 frames > 2 x 4
  EXPECT_TRUE(IsCorrectDetection(Range(12, 13), corridor));   // exactly half
  EXPECT_FALSE(IsCorrectDetection(Range(13, 13), corridor));  // a quarter
  EXPECT_FALSE(IsCorrectDetection({}, corridor));
}

TEST(PlaceDetectionMetricsTest, HandComputedPrecisionRecall) {
  // D1 0-4: half of room_0 (5/10), 5 <= 20: correct.
  // D2 8-23: room_1 10/10, 16 <= 20: correct (corridor 4/4 but 16 > 8;
  //          room_0 only 2/10).
  // D3 26-28: half of the second room_0 (3/6): correct.
  // D4 24-25: unlabelled frames only: wrong.
  // D5 0-9: room_0 again: correct.
  // Precision 4/5; ground-truth places covered: room_0, room_1, room_0' (not
  // the corridor): recall 3/4.
  const PlaceDetectionMetrics m = EvaluatePlaceDetection(
      {Range(0, 4), Range(8, 23), Range(26, 28), Range(24, 25), Range(0, 9)}, Labels());
  EXPECT_EQ(m.detected, 5);
  EXPECT_EQ(m.correct, 4);
  EXPECT_EQ(m.ground_truth_places, 4);
  EXPECT_EQ(m.covered, 3);
  EXPECT_DOUBLE_EQ(m.precision, 0.8);
  EXPECT_DOUBLE_EQ(m.recall, 0.75);

  // One long detection correct for two short neighbours covers both.
  const std::vector<std::string> two = {"a", "a", "a", "b", "b", "b"};
  const PlaceDetectionMetrics both = EvaluatePlaceDetection({Range(0, 5)}, two);
  EXPECT_EQ(both.correct, 1);
  EXPECT_EQ(both.covered, 2);

  const PlaceDetectionMetrics none = EvaluatePlaceDetection({}, Labels());
  EXPECT_EQ(none.detected, 0);
  EXPECT_DOUBLE_EQ(none.precision, 0.0);
  EXPECT_DOUBLE_EQ(none.recall, 0.0);
}

TEST(PlaceDetectionMetricsTest, ParsesLabelsByNameOrIndex) {
  const std::string csv =
      "frame,index,place_label,x,y,heading\n"
      "frame_00000.png,0,room_0,0,0,0\n"
      "frame_00002.png,2,corridor_0_1,1,0,0\n";
  auto by_name =
      ParsePlaceLabels(csv, {"/d/frame_00000.png", "/d/frame_00001.png", "/d/frame_00002.png"}, 3);
  ASSERT_TRUE(by_name.ok()) << by_name.status();
  EXPECT_EQ(*by_name, (std::vector<std::string>{"room_0", "", "corridor_0_1"}));
  auto by_index = ParsePlaceLabels(csv, {}, 3);  // in-memory frames: index column
  ASSERT_TRUE(by_index.ok()) << by_index.status();
  EXPECT_EQ(*by_index, *by_name);

  auto out_of_range = ParsePlaceLabels(csv, {}, 2);
  EXPECT_EQ(out_of_range.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(out_of_range.status().message().find("line 3"), std::string::npos);
  auto no_label = ParsePlaceLabels("frame,index\nf.png,0\n", {}, 1);
  EXPECT_NE(no_label.status().message().find("place_label"), std::string::npos);
  EXPECT_FALSE(ParsePlaceLabels("frame,place_label\nf.png\n", {}, 1).ok());
  EXPECT_FALSE(ParsePlaceLabels("", {}, 1).ok());
}

TEST(PlaceDetectionMetricsTest, LoadTraversalReadsTopoSimLabels) {
  SiteOptions site_options;
  site_options.frames = 12;
  site_options.width = 64;
  site_options.height = 48;
  auto site = SyntheticSite::Create(site_options);
  ASSERT_TRUE(site.ok()) << site.status();
  testing::ScratchDir scratch;
  const std::string dir = (scratch.path() / "cloudy").string();
  ASSERT_TRUE(WriteSiteSequence(*site, dir).ok());
  auto t = LoadTraversal(dir);
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->size(), 12);
  ASSERT_EQ(t->place_labels.size(), 12u);
  for (int i = 0; i < 12; ++i) EXPECT_EQ(t->place_labels[i], site->labels()[i].place_label);

  // An explicit file replaces them; a broken one is refused, naming it.
  const std::string other = (scratch.path() / "other.csv").string();
  std::ofstream(other) << "index,place_label\n0,hall\n";
  ASSERT_TRUE(LoadPlaceLabels(other, &*t).ok());
  EXPECT_EQ(t->place_labels[0], "hall");
  EXPECT_EQ(t->place_labels[1], "");
  std::ofstream(other) << "index\n0\n";
  const absl::Status broken = LoadPlaceLabels(other, &*t);
  EXPECT_NE(broken.message().find("other.csv"), std::string::npos) << broken;
}

PlaceDecisionRecord Record(int traversal, bool has_counterpart, bool recognized, bool correct) {
  PlaceDecisionRecord r;
  r.traversal = traversal;
  r.frames = {0, 1, 2};
  r.has_counterpart = has_counterpart;
  r.recognized = recognized;
  r.correct = correct;
  return r;
}

TEST(PlaceReplayTest, CountingRuleOnConstructedDecisions) {
  // Traversal 0 learns two places; traversal 1 has five decisions, 2 one.
  const std::vector<PlaceDecisionRecord> d = {
      Record(0, false, false, false), Record(0, false, false, false),
      Record(1, true, true, true),    Record(1, true, true, false),  // true, false
      Record(1, true, false, false),                                 // a miss
      Record(1, false, true, false),                                 // first-time, recognised
      Record(1, false, false, false),                                // first-time, learned
      Record(2, true, true, true)};
  const PlaceMetrics one = CountRecognitions(d, /*first_revisit=*/1, /*traversal=*/1);
  EXPECT_EQ(one.revisit_places, 5);
  EXPECT_EQ(one.with_counterpart, 3);
  EXPECT_EQ(one.recognitions, 3);
  EXPECT_EQ(one.true_recognitions, 1);
  EXPECT_EQ(one.false_recognitions, 2);
  EXPECT_DOUBLE_EQ(one.precision, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(one.recall, 1.0 / 3.0);
  const PlaceMetrics all = CountRecognitions(d, 1);
  EXPECT_EQ(all.revisit_places, 6);
  EXPECT_EQ(all.recognitions, 4);
  EXPECT_DOUBLE_EQ(all.precision, 0.5);
  EXPECT_DOUBLE_EQ(all.recall, 0.5);  // 2 true / 4 with a counterpart

  const TraversalCounts learn = CountTraversal(d, 0, "cloudy", true);
  EXPECT_EQ(learn.detected, 2);
  EXPECT_EQ(learn.first_time, 2);
  EXPECT_EQ(learn.learned, 2);
  EXPECT_EQ(learn.true_recognitions + learn.false_recognitions, 0);
  const TraversalCounts revisit = CountTraversal(d, 1, "sunny", false);
  EXPECT_EQ(revisit.detected, 5);
  EXPECT_EQ(revisit.first_time, 2);
  EXPECT_EQ(revisit.learned, 2);
  EXPECT_EQ(revisit.true_recognitions, 1);
  EXPECT_EQ(revisit.false_recognitions, 2);
}

// evaluation_test.cc works the figures out: at tau_r 1.0, three revisit
// places, all with a counterpart, three recognitions, one true (A); above
// the largest possible score (2) nothing is recognised and all six places
// are learned. The detector cuts at the black gaps, so each detected place
// lies inside one 20-frame run: detection precision and recall 1.
TEST(EvaluationHarnessTest, TablesOnShortSyntheticSequence) {
  const PanoramaCase k = MakePanoramaCase(/*place_labels=*/true);
  EvaluationConfig config = ThesisConfig();
  config.memory.recognition_threshold = 1.0;
  config.baselines = {"thumbnail"};
  config.tau_r_sweep = {1.0, 2.5};
  config.methods = {IlluminationMethod::kNone};
  auto report = RunEvaluation(k.learn, k.revisit, CorrespondenceTable::ByIndex({70, 70}), config);
  ASSERT_TRUE(report.ok()) << report.status();

  EXPECT_EQ(report->illumination, "adaptive_gamma");
  EXPECT_DOUBLE_EQ(report->places.precision, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(report->places.recall, 1.0 / 3.0);

  // Detection: one row per method and labelled traversal.
  ASSERT_EQ(report->detection.size(), 4u);
  for (const DetectionRow& d : report->detection) {
    if (d.illumination != "adaptive_gamma") continue;
    EXPECT_EQ(d.metrics.detected, 3) << d.traversal;
    EXPECT_EQ(d.metrics.ground_truth_places, 3) << d.traversal;
    EXPECT_DOUBLE_EQ(d.metrics.precision, 1.0) << d.traversal;
    EXPECT_DOUBLE_EQ(d.metrics.recall, 1.0) << d.traversal;
  }

  // Table 2.3 counts of the configured run.
  ASSERT_EQ(report->counts.size(), 2u);
  EXPECT_TRUE(report->counts[0].learn);
  EXPECT_EQ(report->counts[0].detected, 3);
  EXPECT_EQ(report->counts[0].learned, 3);
  EXPECT_EQ(report->counts[1].detected, 3);
  EXPECT_EQ(report->counts[1].first_time, 0);
  EXPECT_EQ(report->counts[1].learned, 0);
  EXPECT_EQ(report->counts[1].true_recognitions, 1);
  EXPECT_EQ(report->counts[1].false_recognitions, 2);

  // Sweep: 2 methods x 2 subplace modes x 2 tau_r.
  ASSERT_EQ(report->sweep.size(), 8u);
  for (const PlaceRun& r : report->sweep) {
    if (r.illumination != "adaptive_gamma") continue;
    if (r.tau_r == 2.5) {
      EXPECT_EQ(r.overall.recognitions, 0);
      EXPECT_EQ(r.overall.learned_places, 6);
      EXPECT_EQ(r.counts[1].learned, 3);
    } else if (r.subplaces) {
      EXPECT_EQ(r.overall.true_recognitions, 1);
      EXPECT_EQ(r.overall.false_recognitions, 2);
    }
  }
  ASSERT_EQ(report->by_method.size(), 2u);
  EXPECT_EQ(report->by_method[1].illumination, "none");

  // Timing was measured for both methods.
  ASSERT_EQ(report->timing.size(), 2u);
  for (const TimingRow& t : report->timing) {
    EXPECT_EQ(t.frames, 140);
    EXPECT_GT(t.descriptor_ms_mean, 0.0);
    EXPECT_GT(t.descriptor_ms_p50, 0.0);
    EXPECT_EQ(t.places, 6);
    EXPECT_GT(t.decision_ms_per_frame, 0.0);
  }

  // Retrieval: the configured method's rows and the baseline, then the other
  // method's bubble rows.
  ASSERT_EQ(report->retrieval.size(), 5u);
  EXPECT_EQ(report->retrieval[0].illumination, "adaptive_gamma");
  EXPECT_EQ(report->retrieval[2].method, "thumbnail");
  EXPECT_EQ(report->retrieval[2].illumination, "");
  EXPECT_EQ(report->retrieval[3].illumination, "none");

  const std::string json = ReportToJson(*report);
  EXPECT_EQ(json.find("{\n  \"precision\": 0.333333,\n  \"recall\": 0.333333,\n  "
                      "\"localisation_precision\": "),
            0u)
      << json.substr(0, 200);
  EXPECT_NE(json.find("\"tau_r_sweep\": ["), std::string::npos);
  EXPECT_NE(json.find("\"recall_at_1_row\": \"bubble_chi2\""), std::string::npos);

  testing::ScratchDir scratch;
  const std::string out = (scratch.path() / "out").string();
  ASSERT_TRUE(WriteReportFiles(*report, out).ok());
  for (const char* name : {"report.md", "report.json", "places.csv", "localisation.csv",
                           "counts.csv", "detection.csv", "tau_r.csv", "retrieval.csv",
                           "timing.csv", "table_2_3.csv"}) {
    EXPECT_TRUE(std::filesystem::is_regular_file(std::filesystem::path(out) / name)) << name;
  }
  std::ifstream tau_csv(std::filesystem::path(out) / "tau_r.csv");
  std::string header, first;
  std::getline(tau_csv, header);
  std::getline(tau_csv, first);
  EXPECT_EQ(header,
            "method,subplaces,tau_r,traversal,revisit places,with counterpart,recognitions,true,"
            "false,precision,recall,map places,loc precision,loc recall,fine recall,"
            "places / 100 frames");
  // Localisation as in evaluation_test.cc's hand-made case: 20 of 60
  // localised frames correct, 68 with a counterpart, 6 places in 140 frames.
  EXPECT_EQ(first,
            "adaptive_gamma,yes,1.00,all revisits,3,3,3,1,2,0.333,0.333,3,0.333,0.294,0.294,4.29");
  std::ifstream table_csv(std::filesystem::path(out) / "table_2_3.csv");
  std::getline(table_csv, header);
  std::getline(table_csv, first);
  EXPECT_EQ(header,
            "method,learn learned,learn recognised,revisit detected (first-time),revisit learned,"
            "revisit recognised");
  EXPECT_EQ(first, "adaptive_gamma,3,0T + 0F,3(0),0,1T + 2F");
  const cv::Mat plot = cv::imread((std::filesystem::path(out) / "pr_revisit.png").string());
  EXPECT_GT(plot.cols, PrPlotOptions().width);  // plus the legend
  EXPECT_EQ(plot.rows, PrPlotOptions().height);
}

// The same case through a loopback server: the learn traversal's three
// places are learned there too (the memory learns while it holds fewer than
// three), so every figure equals the in-process run's: precision and recall
// 1/3, one true and two false recognitions, detection precision/recall 1.
TEST(ServerReplayTest, MatchesInProcessRunOnShortSyntheticSequence) {
  const PanoramaCase k = MakePanoramaCase(/*place_labels=*/true);
  EvaluationConfig config = ThesisConfig();
  config.memory.recognition_threshold = 1.0;
  testing::ScratchDir scratch;
  auto server =
      server::ToposServer::Start(topos::testing::LoopbackOptions((scratch.path() / "db").string()));
  ASSERT_TRUE(server.ok()) << server.status();
  ServerReplayOptions options;
  options.target = absl::StrCat("127.0.0.1:", (*server)->port());
  options.map_id = "eval-test";
  options.config = ResolvedConfig({config.descriptor, config.detector, config.memory});
  options.illumination = "adaptive_gamma";
  options.tau_r = 1.0;
  auto report = RunServerEvaluation(k.learn, k.revisit, CorrespondenceTable::ByIndex({70, 70}),
                                    /*tolerance=*/2, options);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->places.revisit_places, 3);
  EXPECT_EQ(report->places.with_counterpart, 3);
  EXPECT_EQ(report->places.true_recognitions, 1);
  EXPECT_EQ(report->places.false_recognitions, 2);
  EXPECT_DOUBLE_EQ(report->places.precision, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(report->places.recall, 1.0 / 3.0);
  EXPECT_EQ(report->places.learned_places, 3);
  ASSERT_EQ(report->counts.size(), 2u);
  EXPECT_EQ(report->counts[0].learned, 3);
  EXPECT_EQ(report->counts[1].detected, 3);
  ASSERT_EQ(report->detection.size(), 2u);
  for (const DetectionRow& d : report->detection) {
    EXPECT_DOUBLE_EQ(d.metrics.precision, 1.0) << d.traversal;
    EXPECT_DOUBLE_EQ(d.metrics.recall, 1.0) << d.traversal;
  }
  ASSERT_EQ(report->timing.size(), 1u);
  EXPECT_EQ(report->timing[0].frames, 140);
  EXPECT_TRUE(report->retrieval.empty());
  EXPECT_NE(ReportToJson(*report).find("\"recall_at_1\": null"), std::string::npos);

  // The map now holds places: a second run on it is refused.
  auto again =
      RunServerEvaluation(k.learn, k.revisit, CorrespondenceTable::ByIndex({70, 70}), 2, options);
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists);
  (*server)->Shutdown();
}

double ColourDistance(const cv::Vec3b& pixel, const cv::Scalar& colour) {
  double d = 0;
  for (int c = 0; c < 3; ++c) d += std::abs(pixel[c] - colour[c]);
  return d;
}

TEST(PrPlotTest, DrawsTheCurveOfATinyDistanceMatrix) {
  // q0 -> r0 (0.1, right), q1 -> r1 (0.2, right), q2 -> r0 (0.3, wrong):
  // points (R 1/3, P 1), (R 2/3, P 1), (R 2/3, P 2/3); AUC-PR 2/3.
  float values[] = {0.1f, 0.9f, 0.9f, 0.9f, 0.2f, 0.9f, 0.3f, 0.9f, 0.9f};
  const cv::Mat distances(3, 3, CV_32F, values);
  auto truth = RetrievalGroundTruth::ByIndex(3, 3, 0);
  ASSERT_TRUE(truth.ok());
  auto m = EvaluateRetrieval(distances, *truth);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->pr_curve.size(), 3u);
  EXPECT_DOUBLE_EQ(m->pr_curve[0].recall, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(m->pr_curve[1].precision, 1.0);
  EXPECT_DOUBLE_EQ(m->pr_curve[2].precision, 2.0 / 3.0);
  EXPECT_NEAR(m->auc_pr, 2.0 / 3.0, 1e-12);

  const PrPlotOptions options;
  auto plot = DrawPrecisionRecallPlot({{"tiny", m->pr_curve}}, "tiny", options);
  ASSERT_TRUE(plot.ok()) << plot.status();
  ASSERT_EQ(plot->type(), CV_8UC3);
  EXPECT_EQ(plot->rows, options.height);
  const cv::Scalar colour = CurveColour(0);
  // On the curve: the top run and the drop at recall 2/3.
  EXPECT_LT(ColourDistance(plot->at<cv::Vec3b>(PlotPixel(options, 0.5, 1.0)), colour), 90);
  EXPECT_LT(ColourDistance(plot->at<cv::Vec3b>(PlotPixel(options, 2.0 / 3.0, 5.0 / 6.0)), colour),
            90);
  // Off the curve, away from grid lines and legend: white.
  EXPECT_EQ(plot->at<cv::Vec3b>(PlotPixel(options, 0.9, 0.5)), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(plot->at<cv::Vec3b>(PlotPixel(options, 0.5, 0.5)), cv::Vec3b(255, 255, 255));

  PrPlotOptions tiny;
  tiny.width = 10;
  EXPECT_FALSE(DrawPrecisionRecallPlot({}, "x", tiny).ok());
  EXPECT_FALSE(DrawPrecisionRecallPlot({{"nan", {{0.0, std::nan(""), 0.5}}}}, "x", options).ok());
  testing::ScratchDir scratch;
  EXPECT_FALSE(
      WritePrecisionRecallPlot({}, "x", (scratch.path() / "no" / "dir.png").string()).ok());
}

}  // namespace
}  // namespace topos::bench
