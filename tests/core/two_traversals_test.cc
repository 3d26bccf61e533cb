// Integration of the whole core on real data: GardensPoint day_right is
// streamed through the map defaults' descriptor -> place detector -> place
// memory and learned, then night_right is observed (recognise or learn).
// Ground truth: frame i of one traversal shows the place of frame i of the
// other (±2 frames, as the evaluation counts).
//
// Scored with the harness's rules (bench/lib/place_replay.h for places,
// bench/lib/localisation_metrics.h for frames), so that under-segmenting
// cannot pass: one place per traversal scores 0.5 places per 100 frames.
// Measured with the issue-9 defaults (2026-12-18): 14 night places, 7.0 per
// 100 frames, median 12.5 frames, 0 recognised (0 false); EVALUATION.md.
// The pre-issue-9 defaults, chosen on this pair, localised 0.74 / 0.60 at
// 2.0 places per 100 frames; the new ones trade that recall for no false
// merge on the validation pairs walked to the side.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "bench/lib/localisation_metrics.h"
#include "bench/lib/place_replay.h"
#include "bench/lib/traversal.h"
#include "core/pipeline_options.h"
#include "gtest/gtest.h"
#include "tests/support/test_data.h"

namespace topos {
namespace {

constexpr int kTolerance = 2;

TEST(TwoTraversalsTest, NightLocalisesInDayPlacesWithoutUnderSegmenting) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const PipelineOptions options = DefaultPipelineOptions();
  ASSERT_TRUE(options.Validate().ok());
  absl::StatusOr<std::unique_ptr<BubbleDescriptor>> extractor =
      BubbleDescriptor::Create(options.descriptor);
  ASSERT_TRUE(extractor.ok()) << extractor.status();
  std::vector<bench::DetectedTraversal> detected;
  std::vector<int> sizes;
  for (const char* name : {"day_right", "night_right"}) {
    absl::StatusOr<bench::Traversal> t = bench::LoadTraversal((gp / name).string());
    ASSERT_TRUE(t.ok()) << t.status();
    ASSERT_EQ(t->size(), 200);
    std::vector<FrameFeatures> features;
    for (int i = 0; i < t->size(); ++i) {
      absl::StatusOr<cv::Mat> frame = bench::DecodeFrame(*t, i);
      ASSERT_TRUE(frame.ok()) << frame.status();
      FrameFeatures f;
      ASSERT_TRUE((*extractor)->Compute(*frame, &f).ok());
      features.push_back(std::move(f));
    }
    absl::StatusOr<bench::DetectedTraversal> d =
        bench::DetectPlaces(static_cast<int>(detected.size()), features, options.detector);
    ASSERT_TRUE(d.ok()) << d.status();
    detected.push_back(std::move(*d));
    sizes.push_back(t->size());
  }
  const bench::CorrespondenceTable gt = bench::CorrespondenceTable::ByIndex(sizes);
  absl::StatusOr<bench::ReplayResult> replay = bench::ReplayMemory(
      detected, {"day", "night"}, 1, options.memory, /*subplaces=*/true, gt, kTolerance);
  ASSERT_TRUE(replay.ok()) << replay.status();
  const bench::PlaceMetrics& p = replay->overall;
  const bench::LocalisationMetrics l =
      bench::ScoreLocalisation(replay->decisions, sizes, gt, 1, {kTolerance, 50});
  std::printf(
      "places: %d revisit, %d T + %d F; frames: %d localised, %d correct of %d with a "
      "counterpart (fine %d); %.2f places per 100 frames, median %.1f frames\n",
      p.revisit_places, p.true_recognitions, p.false_recognitions, l.localised, l.correct,
      l.with_counterpart, l.fine_correct, l.granularity.places_per_100_frames,
      l.granularity.median_frames_per_place);
  // The issue-9 defaults are precision-first: on this report-only pair they
  // make places of tens of frames and merge no night place into a wrong day
  // place, but recognise few or none of them (EVALUATION.md, "Map defaults
  // for robots on different lines": day -> night across the route is where
  // they fall short). Pinned: fine places, no false merge, and whatever is
  // localised is localised right.
  EXPECT_GE(l.granularity.places_per_100_frames, 4.0) << "under-segmented";
  EXPECT_LE(l.granularity.median_frames_per_place, 30.0);
  EXPECT_EQ(p.false_recognitions, 0);
  if (l.localised > 0) {
    EXPECT_GE(l.precision, 0.9);
  }
}

}  // namespace
}  // namespace topos
