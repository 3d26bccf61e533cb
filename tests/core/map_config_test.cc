// topos.v1.MapConfig <-> core options: unset fields take the map defaults,
// the thesis's descriptor stays selectable, and the resolved config says
// exactly what a map uses.
#include "core/map_config.h"

#include <cmath>
#include <limits>

#include "base/field_status.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace topos {
namespace {

using ::testing::HasSubstr;

TEST(MapConfigTest, EmptyConfigIsTheMapDefaults) {
  absl::StatusOr<PipelineOptions> s = ResolveMapConfig(topos::v1::MapConfig());
  ASSERT_TRUE(s.ok()) << s.status();
  const PipelineOptions d = DefaultPipelineOptions();
  EXPECT_TRUE(s->descriptor.gradient_block);
  EXPECT_EQ(s->descriptor.illumination.method, d.descriptor.illumination.method);
  EXPECT_EQ(s->detector.intensity_coherency_threshold, d.detector.intensity_coherency_threshold);
  EXPECT_EQ(s->memory.recognition_threshold, d.memory.recognition_threshold);
  EXPECT_EQ(s->memory.descriptor_length, kGradientBlockLength);
  EXPECT_TRUE(s->Validate().ok());
}

TEST(MapConfigTest, ThesisDescriptorIsSelectableAndRoundTrips) {
  topos::v1::MapConfig config;
  config.mutable_descriptor_config()->set_gradient_block(false);
  config.mutable_illumination()->set_method(topos::v1::ILLUMINATION_METHOD_ADAPTIVE_GAMMA);
  absl::StatusOr<PipelineOptions> s = ResolveMapConfig(config);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_FALSE(s->descriptor.gradient_block);
  EXPECT_EQ(s->detector.descriptor_length, kBubbleDescriptorLength);
  EXPECT_EQ(s->memory.descriptor_length, kBubbleDescriptorLength);
  EXPECT_EQ(s->descriptor.illumination.method, IlluminationMethod::kAdaptiveGamma);

  // The stored, fully resolved config resolves to the same settings.
  const topos::v1::MapConfig resolved = ResolvedConfig(*s);
  EXPECT_TRUE(resolved.descriptor_config().has_gradient_block());
  absl::StatusOr<PipelineOptions> again = ResolveMapConfig(resolved);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->descriptor.gradient_block, s->descriptor.gradient_block);
  EXPECT_EQ(again->memory.descriptor_length, s->memory.descriptor_length);
  EXPECT_EQ(again->detector.hue_coherency_threshold, s->detector.hue_coherency_threshold);
}

// A map stored before the gradient block existed has a fully resolved
// config without descriptor_config: it keeps the bubbles alone.
TEST(MapConfigTest, StoredConfigWithoutTheBlockKeepsTheBubblesAlone) {
  topos::v1::MapConfig config;
  config.mutable_detector()->set_min_place_frames(15);
  absl::StatusOr<PipelineOptions> stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_FALSE(stored->descriptor.gradient_block);
  EXPECT_EQ(stored->memory.descriptor_length, kBubbleDescriptorLength);
  absl::StatusOr<PipelineOptions> fresh = ResolveMapConfig(config);
  ASSERT_TRUE(fresh.ok());
  EXPECT_TRUE(fresh->descriptor.gradient_block);
  // A stored config that says so keeps the block.
  config.mutable_descriptor_config()->set_gradient_block(true);
  stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok());
  EXPECT_TRUE(stored->descriptor.gradient_block);
}

// A map stored before segmentation / recognition_rule existed keeps the
// coherency detector and the tree walk with the rigid ρ, whatever today's
// defaults are; a stored config that names them keeps what it names.
TEST(MapConfigTest, StoredConfigWithoutTheRulesKeepsCoherencyAndTheTreeWalk) {
  topos::v1::MapConfig config;
  config.mutable_descriptor_config()->set_gradient_block(true);
  config.mutable_memory()->set_recognition_threshold(0.85);
  absl::StatusOr<PipelineOptions> stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->detector.segmentation, Segmentation::kCoherency);
  EXPECT_EQ(stored->detector.stream_mean_prior_frames, 0);
  EXPECT_EQ(stored->memory.rule, RecognitionRule::kTreeWalk);
  EXPECT_EQ(stored->memory.node_retrain_budget, -1);  // the tree walk retrains at once
  EXPECT_EQ(stored->memory.max_column_shift, 0);
  EXPECT_EQ(stored->memory.view_column_length, 0);

  config.mutable_detector()->set_segmentation(topos::v1::SEGMENTATION_VIEW_CHANGE);
  config.mutable_detector()->set_change_window(4);
  config.mutable_memory()->set_recognition_rule(topos::v1::RECOGNITION_RULE_BEST_PLACE);
  config.mutable_memory()->set_recognition_margin(0.125);
  config.mutable_memory()->set_view_column_length(108);
  config.mutable_memory()->set_max_column_shift(1);
  stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->detector.segmentation, Segmentation::kViewChange);
  EXPECT_EQ(stored->detector.change_window, 4);
  EXPECT_EQ(stored->memory.rule, RecognitionRule::kBestPlace);
  EXPECT_EQ(stored->memory.node_retrain_budget,
            DefaultPipelineOptions().memory.node_retrain_budget);
  EXPECT_EQ(stored->memory.recognition_margin, 0.125);
  EXPECT_EQ(stored->memory.max_column_shift, 1);

  // ResolvedConfig writes every new field, so the stored form round-trips.
  const topos::v1::MapConfig resolved = ResolvedConfig(*stored);
  EXPECT_TRUE(resolved.detector().has_segmentation());
  EXPECT_TRUE(resolved.memory().has_recognition_rule());
  absl::StatusOr<PipelineOptions> again = ResolveStoredMapConfig(resolved);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->detector.segmentation, Segmentation::kViewChange);
  EXPECT_EQ(again->detector.change_window, 4);
  EXPECT_EQ(again->memory.rule, RecognitionRule::kBestPlace);
  EXPECT_EQ(again->memory.recognition_margin, 0.125);
  EXPECT_EQ(again->memory.view_column_length, 108);
}

// The path rule's threshold is stored only when the rule is on; a stored
// config without it (made before it existed, or with the rule off) is off,
// whatever the map default.
TEST(MapConfigTest, StoredConfigWithoutThePathThresholdHasThePathRuleOff) {
  topos::v1::MapConfig config;
  config.mutable_memory()->set_recognition_rule(topos::v1::RECOGNITION_RULE_BEST_PLACE);
  config.mutable_memory()->set_recognition_threshold(0.95);
  absl::StatusOr<PipelineOptions> stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_FALSE(stored->memory.path_rule());
  EXPECT_FALSE(ResolvedConfig(*stored).memory().has_path_threshold());

  config.mutable_memory()->set_path_threshold(0.75);
  stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->memory.path_threshold, 0.75);
  EXPECT_TRUE(stored->memory.path_rule());
  const topos::v1::MapConfig resolved = ResolvedConfig(*stored);
  ASSERT_TRUE(resolved.memory().has_path_threshold());
  EXPECT_EQ(resolved.memory().path_threshold(), 0.75);

  config.mutable_memory()->set_path_threshold(std::nan(""));
  absl::StatusOr<PipelineOptions> bad = ResolveMapConfig(config);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("path_threshold"), std::string_view::npos);
}

// The band rule, like the path rule: stored only when on; a stored config
// without its threshold is off, whatever the map default; bad values name
// the field.
TEST(MapConfigTest, BandRuleIsStoredWhenOnAndBadValuesNameTheField) {
  topos::v1::MapConfig config;
  config.mutable_memory()->set_recognition_rule(topos::v1::RECOGNITION_RULE_BEST_PLACE);
  config.mutable_memory()->set_recognition_threshold(0.95);
  absl::StatusOr<PipelineOptions> stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_FALSE(stored->memory.band_rule());
  EXPECT_FALSE(ResolvedConfig(*stored).memory().has_band_threshold());

  config.mutable_memory()->set_band_threshold(0.5);
  config.mutable_memory()->set_band_margin(0.04);
  config.mutable_memory()->set_band_fraction(0.6);
  stored = ResolveStoredMapConfig(config);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_TRUE(stored->memory.band_rule());
  EXPECT_EQ(stored->memory.band_threshold, 0.5);
  EXPECT_EQ(stored->memory.band_margin, 0.04);
  EXPECT_EQ(stored->memory.band_fraction, 0.6);
  const topos::v1::MapConfig resolved = ResolvedConfig(*stored);
  EXPECT_EQ(resolved.memory().band_threshold(), 0.5);
  EXPECT_EQ(resolved.memory().band_margin(), 0.04);
  EXPECT_EQ(resolved.memory().band_fraction(), 0.6);
  absl::StatusOr<PipelineOptions> again = ResolveStoredMapConfig(resolved);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->memory.band_threshold, 0.5);

  struct Bad {
    const char* field;
    void (*set)(topos::v1::MemoryConfig*);
  };
  const Bad bad[] = {
      {"band_threshold", [](topos::v1::MemoryConfig* m) { m->set_band_threshold(std::nan("")); }},
      {"band_margin", [](topos::v1::MemoryConfig* m) { m->set_band_margin(-0.1); }},
      {"band_fraction", [](topos::v1::MemoryConfig* m) { m->set_band_fraction(0.0); }},
      {"band_fraction", [](topos::v1::MemoryConfig* m) { m->set_band_fraction(1.2); }},
  };
  for (const Bad& b : bad) {
    topos::v1::MapConfig c = config;
    b.set(c.mutable_memory());
    absl::StatusOr<PipelineOptions> r = ResolveMapConfig(c);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << b.field;
    EXPECT_NE(r.status().message().find(b.field), std::string_view::npos) << r.status();
    EXPECT_NE(r.status().message().find("map.config.memory"), std::string_view::npos) << r.status();
  }
}

// The floor on the robot's own places: the map default for a new map
// (docs/evaluation/evidence-checks.md: 0.01), always stored, and off for a
// stored config made before the field existed, so that map's decisions stay
// what they were.
TEST(MapConfigTest, OwnPlaceFloorIsTheDefaultForNewMapsAndOffForOldOnes) {
  absl::StatusOr<PipelineOptions> fresh = ResolveMapConfig(topos::v1::MapConfig());
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  EXPECT_DOUBLE_EQ(fresh->memory.min_own_place_svm_votes, 0.01);
  const topos::v1::MapConfig resolved = ResolvedConfig(*fresh);
  ASSERT_TRUE(resolved.memory().has_min_own_place_svm_votes());
  EXPECT_DOUBLE_EQ(resolved.memory().min_own_place_svm_votes(), 0.01);
  absl::StatusOr<PipelineOptions> again = ResolveStoredMapConfig(resolved);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_DOUBLE_EQ(again->memory.min_own_place_svm_votes, 0.01);

  // A config stored before the field: every other field set, this one not.
  topos::v1::MapConfig old = resolved;
  old.mutable_memory()->clear_min_own_place_svm_votes();
  absl::StatusOr<PipelineOptions> stored = ResolveStoredMapConfig(old);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->memory.min_own_place_svm_votes, 0.0);
  EXPECT_EQ(ResolvedConfig(*stored).memory().min_own_place_svm_votes(), 0.0);

  topos::v1::MapConfig chosen;
  chosen.mutable_memory()->set_min_own_place_svm_votes(0.25);
  absl::StatusOr<PipelineOptions> set = ResolveMapConfig(chosen);
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_EQ(set->memory.min_own_place_svm_votes, 0.25);
  chosen.mutable_memory()->set_min_own_place_svm_votes(0.0);
  set = ResolveMapConfig(chosen);
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_EQ(set->memory.min_own_place_svm_votes, 0.0);
}

TEST(MapConfigTest, OwnPlaceFloorOutOfRangeNamesTheField) {
  for (double bad : {-0.01, 1.5, std::nan(""), std::numeric_limits<double>::infinity()}) {
    topos::v1::MapConfig config;
    config.mutable_memory()->set_min_own_place_svm_votes(bad);
    absl::StatusOr<PipelineOptions> r = ResolveMapConfig(config);
    ASSERT_TRUE(absl::IsInvalidArgument(r.status())) << bad;
    EXPECT_EQ(FieldOf(r.status()), "map.config.memory.min_own_place_svm_votes") << r.status();
    EXPECT_THAT(std::string(r.status().message()), HasSubstr("[0, 1]"));
    EXPECT_TRUE(absl::IsInvalidArgument(ResolveStoredMapConfig(config).status())) << bad;
  }
}

TEST(MapConfigTest, UnknownRuleOrSegmentationNamesTheField) {
  topos::v1::MapConfig config;
  config.mutable_memory()->set_recognition_rule(static_cast<topos::v1::RecognitionRule>(7));
  absl::StatusOr<PipelineOptions> s = ResolveMapConfig(config);
  ASSERT_TRUE(absl::IsInvalidArgument(s.status()));
  EXPECT_THAT(std::string(s.status().message()), HasSubstr("memory.recognition_rule"));
  config.clear_memory();
  config.mutable_detector()->set_segmentation(static_cast<topos::v1::Segmentation>(9));
  s = ResolveMapConfig(config);
  ASSERT_TRUE(absl::IsInvalidArgument(s.status()));
  EXPECT_THAT(std::string(s.status().message()), HasSubstr("detector.segmentation"));
}

TEST(MapConfigTest, BadValuesNameTheField) {
  topos::v1::MapConfig config;
  config.mutable_detector()->set_min_place_frames(0);
  absl::StatusOr<PipelineOptions> s = ResolveMapConfig(config);
  ASSERT_TRUE(absl::IsInvalidArgument(s.status()));
  EXPECT_THAT(std::string(s.status().message()), HasSubstr("map.config.detector"));
  EXPECT_THAT(std::string(s.status().message()), HasSubstr("min_place_frames"));
}

}  // namespace
}  // namespace topos
