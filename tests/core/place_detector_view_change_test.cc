// Segmentation kViewChange (rules V1-V5 of core/place_detector.h) and the
// stream mean, on hand-made frames: the bubbles are constant (this
// segmentation never reads them) and the place view is 8 values.
#include <cmath>
#include <vector>

#include "core/place_detector.h"
#include "gtest/gtest.h"
#include "topos/v1/detector_state.pb.h"

namespace topos {
namespace {

constexpr int kView = 8;

PlaceDetectorOptions ViewChangeOptions() {
  PlaceDetectorOptions o;
  o.segmentation = Segmentation::kViewChange;
  o.descriptor_length = kBubbleDescriptorLength + kView;
  o.place_view_begin = kBubbleDescriptorLength;
  o.place_view_length = kView;
  o.change_window = 3;
  o.change_threshold = 0.3;
  o.min_place_frames = 5;
  o.min_window_length = 2;
  o.min_value_mean = 0.1;
  o.min_value_variance = 0.01;
  return o;
}

// Pattern k with a small frame-dependent wobble (correlation with the pure
// pattern > 0.99; different patterns correlate < 0.3).
FrameFeatures Frame(int pattern, int frame, bool informative = true) {
  FrameFeatures f;
  f.descriptor.assign(kBubbleDescriptorLength, 1.0f);
  for (int i = 0; i < kView; ++i) {
    f.descriptor.push_back(2.0f + std::sin(i * (pattern + 1) * 0.9f + pattern * 1.3f) +
                           0.02f * std::sin(frame * 1.7f + i));
  }
  f.value_mean = informative ? 0.5f : 0.0f;
  f.value_variance = 0.1f;
  return f;
}

// Mixes patterns a and b: (1 - alpha) a + alpha b.
FrameFeatures Blend(int a, int b, float alpha, int frame) {
  FrameFeatures fa = Frame(a, frame), fb = Frame(b, frame);
  for (size_t i = 0; i < fa.descriptor.size(); ++i) {
    fa.descriptor[i] = (1 - alpha) * fa.descriptor[i] + alpha * fb.descriptor[i];
  }
  return fa;
}

struct DetectorRun {
  std::vector<std::vector<uint64_t>> places;  // frame ids of each emitted place
  std::vector<int> closed_on;                 // frame index each place closed on (-1: Finish)
  int discarded = 0;
};

DetectorRun Detect(PlaceDetector& detector, const std::vector<FrameFeatures>& frames,
                   uint64_t first_id = 0, bool finish = true) {
  DetectorRun run;
  for (size_t k = 0; k < frames.size(); ++k) {
    absl::StatusOr<FrameResult> r = detector.Push(first_id + k, frames[k]);
    EXPECT_TRUE(r.ok()) << r.status();
    if (r->closed_place) {
      run.places.push_back(r->closed_place->frame_ids);
      run.closed_on.push_back(static_cast<int>(k));
    }
    run.discarded += r->discarded_place_frames;
  }
  if (finish) {
    FinishResult f = detector.Finish();
    if (f.closed_place) {
      run.places.push_back(f.closed_place->frame_ids);
      run.closed_on.push_back(-1);
    }
    run.discarded += f.discarded_place_frames;
  }
  return run;
}

std::vector<uint64_t> Ids(uint64_t first, uint64_t last) {
  std::vector<uint64_t> ids;
  for (uint64_t i = first; i <= last; ++i) ids.push_back(i);
  return ids;
}

TEST(ViewChangeTest, CutsWhereTheViewChanges) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 20; ++k) frames.push_back(Frame(0, k));
  for (int k = 20; k < 40; ++k) frames.push_back(Frame(1, k));
  PlaceDetector d = *PlaceDetector::Create(ViewChangeOptions());
  const DetectorRun run = Detect(d, frames);
  ASSERT_EQ(run.places.size(), 2u);
  EXPECT_EQ(run.places[0], Ids(0, 19));
  EXPECT_EQ(run.places[1], Ids(20, 39));
  // Frame 20 is decided when frame 20 + 2W - 1 = 25 arrives (rule V3).
  EXPECT_EQ(run.closed_on[0], 25);
  EXPECT_EQ(run.closed_on[1], -1);
}

TEST(ViewChangeTest, ACoherentRunIsOnePlace) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 40; ++k) frames.push_back(Frame(2, k));
  PlaceDetector d = *PlaceDetector::Create(ViewChangeOptions());
  const DetectorRun run = Detect(d, frames);
  ASSERT_EQ(run.places.size(), 1u);
  EXPECT_EQ(run.places[0], Ids(0, 39));
}

TEST(ViewChangeTest, AGradualChangeCutsOnceAtItsPeak) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 20; ++k) frames.push_back(Frame(0, k));
  for (int k = 0; k < 3; ++k) frames.push_back(Blend(0, 1, 0.25f * (k + 1), 20 + k));
  for (int k = 23; k < 43; ++k) frames.push_back(Frame(1, k));
  PlaceDetector d = *PlaceDetector::Create(ViewChangeOptions());
  const DetectorRun run = Detect(d, frames);
  ASSERT_EQ(run.places.size(), 2u);
  // The cut lies inside the blend, and the two places tile the stream.
  const uint64_t cut = run.places[1].front();
  EXPECT_GE(cut, 20u);
  EXPECT_LE(cut, 23u);
  EXPECT_EQ(run.places[0], Ids(0, cut - 1));
  EXPECT_EQ(run.places[1], Ids(cut, 42));
}

TEST(ViewChangeTest, NoCutBeforeTheCurrentPlaceHasTauPFrames) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 4; ++k) frames.push_back(Frame(0, k));  // τ_p = 5
  for (int k = 4; k < 30; ++k) frames.push_back(Frame(1, k));
  PlaceDetector d = *PlaceDetector::Create(ViewChangeOptions());
  const DetectorRun run = Detect(d, frames);
  ASSERT_EQ(run.places.size(), 1u);
  EXPECT_EQ(run.places[0], Ids(0, 29));
}

TEST(ViewChangeTest, BelowTheThresholdThereIsNoCut) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 20; ++k) frames.push_back(Frame(0, k));
  for (int k = 20; k < 40; ++k) frames.push_back(Frame(1, k));
  PlaceDetectorOptions o = ViewChangeOptions();
  o.change_threshold = 1.9;  // c <= 2 always; these patterns change by less
  PlaceDetector d = *PlaceDetector::Create(o);
  EXPECT_EQ(Detect(d, frames).places.size(), 1u);
}

TEST(ViewChangeTest, UninformativeFramesAreSkippedButALongRunIsAGap) {
  // Two uninformative frames (τ_w = 2) inside a place: skipped.
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 10; ++k) frames.push_back(Frame(0, k));
  frames.push_back(Frame(0, 10, false));
  frames.push_back(Frame(0, 11, false));
  for (int k = 12; k < 24; ++k) frames.push_back(Frame(0, k));
  PlaceDetector d = *PlaceDetector::Create(ViewChangeOptions());
  DetectorRun run = Detect(d, frames);
  ASSERT_EQ(run.places.size(), 1u);
  EXPECT_EQ(run.places[0].size(), 22u);

  // Three in a row: a gap closes the place on the third.
  frames.insert(frames.begin() + 12, Frame(0, 12, false));
  PlaceDetector e = *PlaceDetector::Create(ViewChangeOptions());
  run = Detect(e, frames);
  ASSERT_EQ(run.places.size(), 2u);
  EXPECT_EQ(run.places[0], Ids(0, 9));
  EXPECT_EQ(run.closed_on[0], 12);
  EXPECT_EQ(run.places[1].size(), 12u);
}

TEST(ViewChangeTest, FinishDiscardsAShortLastPlace) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 3; ++k) frames.push_back(Frame(0, k));
  PlaceDetector d = *PlaceDetector::Create(ViewChangeOptions());
  const DetectorRun run = Detect(d, frames);
  EXPECT_TRUE(run.places.empty());
  EXPECT_EQ(run.discarded, 3);
}

TEST(ViewChangeTest, ARestoredDetectorContinuesExactly) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 20; ++k) frames.push_back(Frame(0, k));
  for (int k = 20; k < 40; ++k) frames.push_back(Frame(1, k));
  for (int k = 40; k < 60; ++k) frames.push_back(Frame(3, k));
  PlaceDetectorOptions o = ViewChangeOptions();
  o.stream_mean_prior_frames = 10;
  PlaceDetector whole = *PlaceDetector::Create(o);
  const DetectorRun expected = Detect(whole, frames);
  ASSERT_EQ(expected.places.size(), 3u);
  for (size_t split : {3u, 22u, 24u, 41u}) {
    PlaceDetector first = *PlaceDetector::Create(o);
    DetectorRun run = Detect(first, {frames.begin(), frames.begin() + split}, 0, /*finish=*/false);
    absl::StatusOr<PlaceDetector> restored = PlaceDetector::FromProto(o, first.ToProto());
    ASSERT_TRUE(restored.ok()) << restored.status();
    EXPECT_EQ(restored->ToProto().SerializeAsString(), first.ToProto().SerializeAsString());
    const DetectorRun rest = Detect(*restored, {frames.begin() + split, frames.end()}, split);
    run.places.insert(run.places.end(), rest.places.begin(), rest.places.end());
    EXPECT_EQ(run.places, expected.places) << "split at " << split;
  }
}

TEST(ViewChangeTest, TheStreamMeanIsSubtractedFromEmittedViews) {
  std::vector<FrameFeatures> frames;
  for (int k = 0; k < 20; ++k) frames.push_back(Frame(0, k));
  for (int k = 20; k < 40; ++k) frames.push_back(Frame(1, k));
  PlaceDetectorOptions o = ViewChangeOptions();
  o.stream_mean_prior_frames = 10;
  PlaceDetector d = *PlaceDetector::Create(o);
  std::optional<DetectedPlace> first;
  for (int k = 0; k < 26 && !first; ++k) first = d.Push(k, frames[k])->closed_place;
  ASSERT_TRUE(first.has_value());
  // Closed on frame 25: the sum holds frames 0..25, over 26 + n0 = 36.
  for (int i = 0; i < kView; ++i) {
    double sum = 0.0;
    for (int k = 0; k <= 25; ++k) sum += frames[k].descriptor[kBubbleDescriptorLength + i];
    const float expected = frames[0].descriptor[kBubbleDescriptorLength + i] -
                           static_cast<float>(sum / 36.0);
    EXPECT_NEAR(first->descriptors[0][i], expected, 1e-5) << i;
  }
  // Without it the views are the frames' own.
  PlaceDetector plain = *PlaceDetector::Create(ViewChangeOptions());
  std::optional<DetectedPlace> raw;
  for (int k = 0; k < 26 && !raw; ++k) raw = plain.Push(k, frames[k])->closed_place;
  ASSERT_TRUE(raw.has_value());
  EXPECT_EQ(raw->descriptors[0],
            std::vector<float>(frames[0].descriptor.begin() + kBubbleDescriptorLength,
                               frames[0].descriptor.end()));
}

TEST(ViewChangeTest, OptionsAndStatesAreValidated) {
  PlaceDetectorOptions o = ViewChangeOptions();
  o.change_window = 0;
  EXPECT_EQ(PlaceDetector::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = ViewChangeOptions();
  o.change_threshold = -1;
  EXPECT_EQ(PlaceDetector::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = ViewChangeOptions();
  o.stream_mean_prior_frames = -1;
  EXPECT_EQ(PlaceDetector::Create(o).status().code(), absl::StatusCode::kInvalidArgument);

  PlaceDetector d = *PlaceDetector::Create(ViewChangeOptions());
  for (int k = 0; k < 4; ++k) ASSERT_TRUE(d.Push(k, Frame(0, k)).ok());
  const v1::PlaceDetectorState state = d.ToProto();
  ASSERT_EQ(state.waiting_frames_size(), 4);
  // A kViewChange state read as kCoherency, and too many waiting frames.
  PlaceDetectorOptions coherency = ViewChangeOptions();
  coherency.segmentation = Segmentation::kCoherency;
  EXPECT_EQ(PlaceDetector::FromProto(coherency, state).status().code(),
            absl::StatusCode::kInvalidArgument);
  v1::PlaceDetectorState bad = state;
  for (int k = 0; k < 2; ++k) *bad.add_waiting_frames() = bad.waiting_frames(0);
  EXPECT_EQ(PlaceDetector::FromProto(ViewChangeOptions(), bad).status().code(),
            absl::StatusCode::kInvalidArgument);
  bad = state;
  bad.add_changes(0.5);  // a score with no frames to compute it from
  EXPECT_EQ(PlaceDetector::FromProto(ViewChangeOptions(), bad).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace topos
