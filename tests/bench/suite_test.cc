// The evaluation suite: manifest grammar (bench/lib/suite.h), pair
// selection, materialised traversals, and the runner's pooling and sweep
// (bench/lib/suite_runner.h) on a tiny synthetic suite.
#include "bench/lib/suite.h"

#include <string>

#include "bench/lib/suite_runner.h"
#include "gtest/gtest.h"
#include "tests/support/test_data.h"

namespace topos::bench {
namespace {

constexpr char kTiny[] = R"(# two small walks of one site and a revisit of each
traversal a sim seed=3 condition=cloudy frames=30 width=160 height=120 lateral=-0.2
traversal b sim seed=3 condition=cloudy frames=30 width=160 height=120 lateral=0.2
traversal c sim seed=3 condition=night frames=30 width=160 height=120 lateral=0.2  # comment
pair ab split=validation group=g learn=a revisit=b quick
pair ac split=validation group=g learn=a revisit=c
pair ca split=report group=h learn=c revisit=a tolerance=1
)";

TEST(SuiteTest, ParsesTheManifest) {
  auto suite = ParseSuite(kTiny);
  ASSERT_TRUE(suite.ok()) << suite.status();
  ASSERT_EQ(suite->traversals.size(), 3u);
  const SuiteTraversal* c = suite->Find("c");
  ASSERT_NE(c, nullptr);
  EXPECT_TRUE(c->synthetic);
  EXPECT_EQ(c->site.condition, LightingCondition::kNight);
  EXPECT_DOUBLE_EQ(c->site.lateral_offset_m, 0.2);
  EXPECT_EQ(c->site.frames, 30);
  ASSERT_EQ(suite->pairs.size(), 3u);
  EXPECT_TRUE(suite->pairs[0].quick);
  EXPECT_EQ(suite->pairs[2].split, SuiteSplit::kReport);
  EXPECT_EQ(suite->pairs[2].tolerance, 1);
  EXPECT_EQ(SelectPairs(*suite, "validation")->size(), 2u);
  EXPECT_EQ(SelectPairs(*suite, "quick")->size(), 1u);
  EXPECT_EQ(SelectPairs(*suite, "report")->size(), 1u);
  EXPECT_EQ(SelectPairs(*suite, "all")->size(), 3u);
  EXPECT_FALSE(SelectPairs(*suite, "test").ok());
}

TEST(SuiteTest, RefusesBadManifestsNamingTheLine) {
  auto line_of = [](const std::string& text) {
    auto s = ParseSuite(text);
    EXPECT_FALSE(s.ok()) << text;
    return std::string(s.status().message());
  };
  EXPECT_NE(line_of("traversal a sim seed=1\n").find("line 1"), std::string::npos);
  EXPECT_NE(line_of("\ntraversal a sim seed=1 condition=dusk\n").find("line 2"), std::string::npos);
  EXPECT_NE(line_of("traversal a sim seed=1 condition=cloudy lateral=0.9\n").find("lateral"),
            std::string::npos);
  EXPECT_NE(line_of("traversal a folder path=x shift=0.6\n").find("shift"), std::string::npos);
  EXPECT_NE(line_of("traversal a folder first=2\n").find("path"), std::string::npos);
  EXPECT_NE(line_of("traversal a folder path=x\npair p split=test group=g learn=a revisit=a\n")
                .find("split"),
            std::string::npos);
  EXPECT_NE(line_of("traversal a folder path=x\npair p split=report group=g learn=a revisit=b\n")
                .find("unknown traversal b"),
            std::string::npos);
  EXPECT_NE(line_of("traversal a folder path=x\n"
                    "pair p split=report group=g learn=a revisit=a\n"
                    "pair q split=validation group=g learn=a revisit=a\n")
                .find("mixes"),
            std::string::npos);
  EXPECT_NE(line_of("traversal a folder path=x\ntraversal a folder path=y\n").find("twice"),
            std::string::npos);
  EXPECT_NE(line_of("traversal a folder path=x colour=red\n").find("colour"), std::string::npos);
  EXPECT_NE(line_of("# nothing\n").find("no pair"), std::string::npos);
}

TEST(SuiteTest, FolderTraversalsAreSlicedAndTransformed) {
  testing::ScratchDir scratch;
  const std::string dir = (scratch.path() / "walk").string();
  auto site = SyntheticSite::Create([] {
    SiteOptions o;
    o.frames = 6;
    o.width = 64;
    o.height = 48;
    return o;
  }());
  ASSERT_TRUE(site.ok());
  ASSERT_TRUE(WriteSiteSequence(*site, dir).ok());
  auto suite = ParseSuite(
      "traversal w folder path=walk first=2 count=3 shift=0.1\n"
      "traversal long folder path=walk first=4 count=3\n"
      "pair p split=report group=g learn=w revisit=w\n");
  ASSERT_TRUE(suite.ok()) << suite.status();
  auto t = MaterializeTraversal(suite->traversals[0], scratch.path().string());
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->name, "w");
  EXPECT_EQ(t->size(), 3);
  EXPECT_NE(t->frame_paths[0].find("frame_00002.png"), std::string::npos);
  EXPECT_EQ(t->place_labels.size(), 3u);
  EXPECT_DOUBLE_EQ(t->transform.shift, 0.1);
  EXPECT_FALSE(MaterializeTraversal(suite->traversals[1], scratch.path().string()).ok());
}

// Pooled rows are the sums of the pairs' counts; a sweep gives one row per
// value and group, and describes frames only once.
TEST(SuiteTest, PoolsPairsAndSweepsWithoutRedescribing) {
  auto suite = ParseSuite(kTiny);
  ASSERT_TRUE(suite.ok());
  auto pairs = SelectPairs(*suite, "validation");
  ASSERT_TRUE(pairs.ok());
  EvaluationConfig config = DefaultConfig();
  config.baselines = {"thumbnail"};
  config.tau_r_sweep.clear();
  config.sweep_both_subplace_modes = false;
  config.sequence_lengths = {3};
  FeatureCache cache;
  auto outcome = RunSuite(*suite, *pairs, config, "", &cache);
  ASSERT_TRUE(outcome.ok()) << outcome.status();
  ASSERT_EQ(outcome->pairs.size(), 2u);
  ASSERT_EQ(outcome->groups.size(), 1u);
  EXPECT_EQ(cache.computed(), 3);  // a is described once for both pairs
  const GroupOutcome& g = outcome->groups[0];
  EXPECT_EQ(g.pairs, 2);
  int places = 0, frames = 0, correct = 0, seg_frames = 0;
  for (const PairOutcome& p : outcome->pairs) {
    places += p.report.places.revisit_places;
    frames += p.report.localisation.revisit_frames;
    correct += p.report.localisation.correct;
    seg_frames += p.report.references[1].localisation.localised;
  }
  EXPECT_EQ(g.system.places.revisit_places, places);
  EXPECT_EQ(g.system.localisation.revisit_frames, frames);
  EXPECT_EQ(frames, 60);
  EXPECT_EQ(g.system.localisation.correct, correct);
  ASSERT_EQ(g.references.size(), 2u);
  EXPECT_EQ(g.references[1].localisation.localised, seg_frames);
  EXPECT_EQ(g.references[1].localisation.granularity.places, 12);  // 4 traversals of 3 segments
  bool seq_row = false;
  for (const PooledRetrieval& r : g.retrieval) {
    if (r.method == "thumbnail") {
      EXPECT_EQ(r.queries_with_match, 60);
    }
    seq_row |= r.sequence_length == 3;
  }
  EXPECT_TRUE(seq_row);
  const std::string md = SuiteToMarkdown(*outcome);
  EXPECT_NE(md.find("### g (validation, 2 pairs, fewer than 30 revisit places)"), std::string::npos)
      << md;

  auto sweep = RunSweep(*suite, *pairs, config, "", &cache, "tau_r", {0.5, 0.85, 1.5});
  ASSERT_TRUE(sweep.ok()) << sweep.status();
  EXPECT_EQ(sweep->rows.size(), 3u);
  EXPECT_EQ(cache.computed(), 3);
  EXPECT_FALSE(RunSweep(*suite, *pairs, config, "", &cache, "tau_x", {1}).ok());
  EvaluationConfig c = config;
  EXPECT_FALSE(SetSweepParameter("tau_p", 2.5, &c).ok());
  ASSERT_TRUE(SetSweepParameter("tau_p", 4, &c).ok());
  EXPECT_EQ(c.detector.min_place_frames, 4);
  // The issue-9 settings: rule and segmentation by number, the shift in
  // gradient-block columns of 108 values, margins validated together.
  ASSERT_TRUE(SetSweepParameter("rule", 0, &c).ok());
  EXPECT_EQ(c.memory.rule, RecognitionRule::kTreeWalk);
  ASSERT_TRUE(SetSweepParameter("segmentation", 1, &c).ok());
  EXPECT_EQ(c.detector.segmentation, Segmentation::kViewChange);
  EvaluationConfig bad = c;
  EXPECT_FALSE(SetSweepParameter("segmentation", 5, &bad).ok());
  ASSERT_TRUE(SetSweepParameter("column_shift", 0, &c).ok());
  EXPECT_EQ(c.memory.view_column_length, 0);
  ASSERT_TRUE(SetSweepParameter("column_shift", 2, &c).ok());
  EXPECT_EQ(c.memory.view_column_length, 108);
  EXPECT_EQ(c.memory.max_column_shift, 2);
  ASSERT_TRUE(SetSweepParameter("margin", 0.1, &c).ok());
  bad = c;
  EXPECT_FALSE(SetSweepParameter("sequence_margin", 0.2, &bad).ok());
  ASSERT_TRUE(SetSweepParameter("sequence_margin", 0.05, &c).ok());
  EXPECT_DOUBLE_EQ(c.memory.sequence_margin, 0.05);
}

}  // namespace
}  // namespace topos::bench
