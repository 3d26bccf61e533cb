// The documented values of both presets (core/pipeline_options.cc,
// docs/evaluation/pre-issue-9-defaults.md, the original ROS code's launch
// files), stated
// here as numbers: a change of a default must change this test and the
// documents with it, never silently. The map defaults are issue 9's
// "before" state; whoever changes one updates EVALUATION.md's table too.
#include "core/pipeline_options.h"

#include "gtest/gtest.h"

namespace topos {
namespace {

TEST(PipelineDefaultsTest, MapDefaultsAreTheDocumentedValues) {
  const PipelineOptions o = DefaultPipelineOptions();
  ASSERT_TRUE(o.Validate().ok()) << o.Validate();
  // Descriptor: gamma DCT, bubbles + gradient block; the memory on the block.
  EXPECT_EQ(o.descriptor.illumination.method, IlluminationMethod::kGammaDct);
  EXPECT_TRUE(o.descriptor.gradient_block);
  EXPECT_EQ(o.descriptor.descriptor_length(), 1356);
  EXPECT_EQ(o.detector.place_view_begin, 600);
  EXPECT_EQ(o.detector.place_view_size(), 756);
  EXPECT_EQ(o.memory.descriptor_length, 756);
  // Detector: τ_κ 0.04, τ_κHue 1.0, τ_w 2, τ_n 0, τ_p 8, τ_μ 0.1, τ_σ 0.01
  // (τ_μ / τ_σ are PlaceDetectorOptions' own defaults).
  EXPECT_DOUBLE_EQ(o.detector.intensity_coherency_threshold, 0.04);
  EXPECT_DOUBLE_EQ(o.detector.hue_coherency_threshold, 1.0);
  EXPECT_EQ(o.detector.min_window_length, 2);
  EXPECT_EQ(o.detector.window_close_length, 0);
  EXPECT_EQ(o.detector.min_place_frames, 8);
  EXPECT_DOUBLE_EQ(o.detector.min_value_mean, 0.1);
  EXPECT_DOUBLE_EQ(o.detector.min_value_variance, 0.01);
  // Memory: SVM γ 0.1, τ_r 0.85.
  EXPECT_DOUBLE_EQ(o.memory.svm.gamma, 0.1);
  // Issue 9 (EVALUATION.md, "Map defaults for robots on different lines"):
  // chosen on the suite's validation pairs; before it the map used the
  // coherency detector, the tree walk, rigid ρ and τ_r = 0.85, which stored
  // maps keep (map_config_test).
  EXPECT_EQ(o.detector.segmentation, Segmentation::kViewChange);
  EXPECT_EQ(o.detector.change_window, 5);
  EXPECT_DOUBLE_EQ(o.detector.change_threshold, 0.2);
  EXPECT_EQ(o.detector.stream_mean_prior_frames, 0);
  EXPECT_EQ(o.memory.rule, RecognitionRule::kBestPlace);
  EXPECT_EQ(o.memory.node_retrain_budget, 32);  // bounded retraining
  EXPECT_DOUBLE_EQ(o.memory.recognition_margin, 0.05);
  EXPECT_DOUBLE_EQ(o.memory.sequence_margin, 0.05);
  EXPECT_EQ(o.memory.sequence_hops, 1);
  EXPECT_EQ(o.memory.view_column_length, 108);
  EXPECT_EQ(o.memory.max_column_shift, 1);
  EXPECT_DOUBLE_EQ(o.memory.recognition_threshold, 0.95);
  // The path rule: off (docs/evaluation/path-rule.md).
  EXPECT_FALSE(o.memory.path_rule());
  // The SVM-vote floor on the robot's own places: 0.01, chosen on the
  // validation pairs (docs/evaluation/evidence-checks.md).
  EXPECT_DOUBLE_EQ(o.memory.min_own_place_svm_votes, 0.01);
  // The band rule: τ_band 0.5, margin 0.25, half the frames, re-chosen
  // with the floor on the validation pairs (docs/evaluation/band-rule.md).
  EXPECT_TRUE(o.memory.band_rule());
  EXPECT_DOUBLE_EQ(o.memory.band_threshold, 0.5);
  EXPECT_DOUBLE_EQ(o.memory.band_margin, 0.25);
  EXPECT_DOUBLE_EQ(o.memory.band_fraction, 0.5);
  EXPECT_FALSE(o.memory.band_veto);
}

TEST(PipelineDefaultsTest, ThesisPresetIsTheFreiburgAdaptiveGammaLaunch) {
  const PipelineOptions o = ThesisPipelineOptions();
  ASSERT_TRUE(o.Validate().ok()) << o.Validate();
  EXPECT_EQ(o.descriptor.illumination.method, IlluminationMethod::kAdaptiveGamma);
  EXPECT_FALSE(o.descriptor.gradient_block);
  EXPECT_DOUBLE_EQ(o.descriptor.focal_length_px, 466.0);
  EXPECT_EQ(o.descriptor.reference_width, 640);
  EXPECT_EQ(o.memory.descriptor_length, 600);
  // The original ROS code's adaptive-gamma launch file for the Freiburg
  // site: τ_w 3, τ_n 3, τ_κ 0.8,
  // τ_κHue 0.5, τ_μ 0.2, τ_σ 0.001; τ_p 15 (all files); τ_r 1.8 (Table 2.3).
  EXPECT_EQ(o.detector.min_window_length, 3);
  EXPECT_EQ(o.detector.window_close_length, 3);
  EXPECT_EQ(o.detector.min_place_frames, 15);
  EXPECT_DOUBLE_EQ(o.detector.intensity_coherency_threshold, 0.8);
  EXPECT_DOUBLE_EQ(o.detector.hue_coherency_threshold, 0.5);
  EXPECT_DOUBLE_EQ(o.detector.min_value_mean, 0.2);
  EXPECT_DOUBLE_EQ(o.detector.min_value_variance, 0.001);
  EXPECT_DOUBLE_EQ(o.memory.recognition_threshold, 1.8);
  EXPECT_DOUBLE_EQ(o.memory.svm.gamma, 1.0);  // the original's RBF γ
  EXPECT_EQ(o.detector.segmentation, Segmentation::kCoherency);
  EXPECT_EQ(o.memory.rule, RecognitionRule::kTreeWalk);
  EXPECT_EQ(o.memory.node_retrain_budget, -1);
  EXPECT_EQ(o.memory.max_column_shift, 0);
}

}  // namespace
}  // namespace topos
