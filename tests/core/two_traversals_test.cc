// Integration of the whole core on real data: GardensPoint day_right is
// streamed through the map defaults' descriptor -> place detector -> place
// memory and learned, then night_right is observed (recognise or learn).
// Ground truth: frame i of one traversal shows the place of frame i of the
// other (±2 frames, as the evaluation counts). The bar: the night
// traversal recognises more places correctly than it learns wrongly (learns
// as new although the map holds its counterpart) or recognises wrongly.
// The exact figures belong to EVALUATION.md; this test keeps the pipeline
// from silently falling back below that bar.
#include <cstdint>
#include <cstdio>
#include <map>
#include <filesystem>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "core/pipeline_options.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "tests/support/test_data.h"

namespace topos {
namespace {

constexpr int kTolerance = 2;
// Night frame ids are offset so the two traversals never share an id.
constexpr uint64_t kNightOffset = 100000;

struct Outcome {
  int night_places = 0;
  int with_counterpart = 0;
  int true_recognitions = 0;
  int false_recognitions = 0;
  int learned_with_counterpart = 0;
};

std::vector<DetectedPlace> DetectAll(const PipelineOptions& options, const BubbleDescriptor& extractor,
                                     const std::vector<std::filesystem::path>& files,
                                     uint64_t id_offset) {
  absl::StatusOr<PlaceDetector> detector = PlaceDetector::Create(options.detector);
  EXPECT_TRUE(detector.ok()) << detector.status();
  std::vector<DetectedPlace> places;
  for (size_t i = 0; i < files.size(); ++i) {
    const cv::Mat frame = cv::imread(files[i].string(), cv::IMREAD_COLOR);
    EXPECT_FALSE(frame.empty()) << files[i];
    FrameFeatures features;
    absl::Status s = extractor.Compute(frame, &features);
    EXPECT_TRUE(s.ok()) << s;
    absl::StatusOr<FrameResult> r = detector->Push(id_offset + i, features);
    EXPECT_TRUE(r.ok()) << r.status();
    if (r.ok() && r->closed_place) places.push_back(std::move(*r->closed_place));
  }
  FinishResult finish = detector->Finish();
  if (finish.closed_place) places.push_back(std::move(*finish.closed_place));
  return places;
}

// True iff at least half of the night place's frames have a day counterpart
// (±kTolerance) among `day_frames`.
bool HalfHaveCounterparts(const DetectedPlace& place, const std::set<uint64_t>& day_frames) {
  int with = 0;
  for (uint64_t id : place.frame_ids) {
    const int64_t f = static_cast<int64_t>(id - kNightOffset);
    bool found = false;
    for (int64_t g = f - kTolerance; g <= f + kTolerance && !found; ++g) {
      found = g >= 0 && day_frames.count(static_cast<uint64_t>(g)) > 0;
    }
    with += found ? 1 : 0;
  }
  return 2 * with >= static_cast<int>(place.frame_ids.size());
}

TEST(TwoTraversalsTest, NightRecognisesMoreDayPlacesCorrectlyThanItGetsWrong) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const PipelineOptions options = DefaultPipelineOptions();
  ASSERT_TRUE(options.Validate().ok());
  absl::StatusOr<std::unique_ptr<BubbleDescriptor>> extractor =
      BubbleDescriptor::Create(options.descriptor);
  ASSERT_TRUE(extractor.ok()) << extractor.status();
  const auto day_files = testing::ListImages(gp / "day_right");
  const auto night_files = testing::ListImages(gp / "night_right");
  ASSERT_EQ(day_files.size(), 200u);
  ASSERT_EQ(night_files.size(), 200u);

  absl::StatusOr<PlaceMemory> memory = PlaceMemory::Create(options.memory);
  ASSERT_TRUE(memory.ok()) << memory.status();
  for (const DetectedPlace& place : DetectAll(options, **extractor, day_files, 0)) {
    ASSERT_TRUE(memory->Learn(place, "day").ok());
  }
  const int day_places = memory->size();
  ASSERT_GE(day_places, 3) << "too few day places to recognise anything";

  Outcome o;
  for (const DetectedPlace& place : DetectAll(options, **extractor, night_files, kNightOffset)) {
    // The map's day frames, overall and per place, before this decision.
    std::set<uint64_t> day_frames;
    std::map<uint64_t, std::set<uint64_t>> day_frames_of;
    for (const LearnedPlace& p : memory->places()) {
      for (uint64_t id : p.frame_ids) {
        if (id >= kNightOffset) continue;
        day_frames.insert(id);
        day_frames_of[p.id].insert(id);
      }
    }
    const bool has_counterpart = HalfHaveCounterparts(place, day_frames);
    absl::StatusOr<Decision> d = memory->Observe(place, "night");
    ASSERT_TRUE(d.ok()) << d.status();
    ++o.night_places;
    o.with_counterpart += has_counterpart ? 1 : 0;
    if (d->kind == DecisionKind::kRecognized) {
      const bool correct = HalfHaveCounterparts(place, day_frames_of[d->place_id]);
      (correct ? o.true_recognitions : o.false_recognitions)++;
    } else if (has_counterpart) {
      ++o.learned_with_counterpart;
    }
  }
  std::printf("day places %d, night places %d (%d with a counterpart): %d recognised correctly, "
              "%d wrongly, %d learned although known\n",
              day_places, o.night_places, o.with_counterpart, o.true_recognitions,
              o.false_recognitions, o.learned_with_counterpart);
  EXPECT_GT(o.true_recognitions, o.learned_with_counterpart + o.false_recognitions);
}

}  // namespace
}  // namespace topos
