#include "core/pipeline_options.h"

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/gradient_block.h"

namespace topos {

void PipelineOptions::DeriveLengths() {
  detector.descriptor_length = descriptor.descriptor_length();
  if (descriptor.gradient_block) {
    detector.place_view_begin = kGradientBlockBegin;
    detector.place_view_length = kGradientBlockLength;
  } else {
    detector.place_view_begin = 0;
    detector.place_view_length = 0;
    // The sideways shift slides the gradient block's columns; without the
    // block the view has none.
    memory.view_column_length = 0;
    memory.max_column_shift = 0;
  }
  memory.descriptor_length = detector.place_view_size();
}

absl::Status PipelineOptions::Validate() const {
  TOPOS_RETURN_IF_ERROR(descriptor.Validate());
  TOPOS_RETURN_IF_ERROR(detector.Validate());
  if (detector.descriptor_length != descriptor.descriptor_length()) {
    return absl::InvalidArgumentError(
        absl::StrCat("detector.descriptor_length = ", detector.descriptor_length,
                     " but the descriptor has ", descriptor.descriptor_length(), " values"));
  }
  if (memory.descriptor_length != detector.place_view_size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("memory.descriptor_length = ", memory.descriptor_length,
                     " but the detector's place view has ", detector.place_view_size(),
                     " values"));
  }
  // After the lengths: a length mismatch is the clearer message.
  return memory.Validate();
}

PipelineOptions ThesisPipelineOptions() {
  PipelineOptions o;
  o.descriptor.illumination.method = IlluminationMethod::kAdaptiveGamma;
  o.descriptor.focal_length_px = 466.0;
  o.descriptor.reference_width = 640;
  o.descriptor.gradient_block = false;
  // The original ROS code's adaptive-gamma launch values for Freiburg.
  o.detector.min_window_length = 3;
  o.detector.window_close_length = 3;
  o.detector.min_place_frames = 15;
  o.detector.intensity_coherency_threshold = 0.8;
  o.detector.hue_coherency_threshold = 0.5;
  o.detector.min_value_mean = 0.2;
  o.detector.min_value_variance = 0.001;
  o.memory.recognition_threshold = 1.8;  // Table 2.3
  o.DeriveLengths();
  return o;
}

// Chosen on GardensPoint day_right -> night_right and checked on the
// synthetic site (docs/evaluation/pre-issue-9-defaults.md), measured 2026-12-14; the
// reasons are the ones below, not the best cell of a table.
PipelineOptions DefaultPipelineOptions() {
  PipelineOptions o;
  // The bubbles alone retrieve the right frame across day/night near
  // chance (R@1 0.02-0.05 under every method); with the gradient block the
  // place memory's ρ gets R@1 0.68-0.79 (thumbnail baseline 0.27, ORB 0.08).
  o.descriptor.gradient_block = true;
  // Gamma DCT, not the thesis's adaptive gamma: with the gradient block it
  // retrieves best on both shared sequences (GardensPoint night -> day R@1
  // 0.79 vs 0.68; synthetic sunny / night -> cloudy 0.84 / 0.95 vs
  // 0.78 / 0.94) and recognises more places at precision 1 on GardensPoint
  // (recall 0.75 vs 0.33); adaptive gamma recognises more on the synthetic
  // site (0.78 vs 0.63), so neither wins everything, and gamma DCT wins on
  // average (0.69 vs 0.56) and on real data.
  o.descriptor.illumination.method = IlluminationMethod::kGammaDct;
  // Coherency thresholds at the scale of this descriptor, not the thesis's:
  // consecutive-frame χ² of the intensity block is ≈ 0.003 (median) and
  // 0.02-0.03 (90th-95th percentile) on day_right under gamma DCT, 0.003 /
  // 0.013-0.02 on night_right, so the launch τ_κ = 0.8 made every frame
  // coherent (one place per traversal). τ_κ = 0.04 only cuts at the largest
  // jumps (results were the same for 0.015-0.04). The hue block's median is
  // ≈ 0.4 (day) / 0.5 (night): τ_κHue = 1 cuts at about the 80th percentile,
  // where the launch 0.5 cut half of all frames; it is the sensitive knob
  // (1.5 merged each traversal into one or two places).
  o.detector.intensity_coherency_threshold = 0.04;
  o.detector.hue_coherency_threshold = 1.0;
  // GardensPoint moves ~1-2 m between frames: a turn is two or three
  // incoherent frames, not the thesis video's dozens. τ_w = 2 lets such a
  // turn separate places, τ_n = 0 closes a window on the first coherent
  // frame after it, and τ_p = 8 keeps places of 8+ frames (15 discarded most
  // of the walk).
  o.detector.min_window_length = 2;
  o.detector.window_close_length = 0;
  o.detector.min_place_frames = 8;
  // The SVMs see 756 scaled values: two frames of one place are at scaled
  // distance² ≈ 12 (median), different places ≈ 25, so γ = 0.1 gives
  // e^-1.2 vs e^-2.5 (γ = 1 made every kernel value ≈ 0).
  o.memory.svm.gamma = 0.1;
  // With night frames the SVMs rarely vote (η ≈ 0), so g ≈ ρ, which is
  // 0.6-0.8 between a night place and the wrong day place and 0.8-1.4 for
  // the right one; a false recognition merges two places for good, a missed
  // one only learns a duplicate (τ_r is set below, for the issue-9 rule).
  // Issue 9: robots that walk different lines. Chosen on the validation
  // pairs of bench/suite/issue9.suite only (sim seeds 1-8 walked 0.5-0.7 m
  // to the side and in other light, GardensPoint frames 0-99 shifted,
  // rolled, zoomed); EVALUATION.md, "Map defaults for robots on different
  // lines", has the sweeps and the report pairs. The rule: place precision
  // >= 0.95 in every validation group, then the most recognitions.
  //
  // Places follow the scene: the coherency rule cut a 200-frame synthetic
  // walk into one or two places (median 186 frames), so nothing finer than
  // "the whole walk" could be recognised; change points of the place
  // view's 5-frame window means (θ = 0.2) give places of ~15 frames
  // (6 per 100 frames) at the same spots on every walk.
  o.detector.segmentation = Segmentation::kViewChange;
  o.detector.change_window = 5;
  o.detector.change_threshold = 0.2;
  // Precision first: the best place must beat the runner-up by 0.05 in g,
  // also along the robot's path (with no margin along the path, places
  // next to the right one were recognised: 36 false of 91 on the lateral
  // pairs). One column of sideways shift (108 values of the gradient
  // block, 1/7 of the view) lets a place seen from a metre to the side
  // score as itself (GardensPoint shifted day: 12 of 20 places vs 5).
  o.memory.rule = RecognitionRule::kBestPlace;
  o.memory.recognition_margin = 0.05;
  o.memory.sequence_margin = 0.05;
  o.memory.view_column_length =
      GradientBlock::kLength / (GradientBlock::kWidth / GradientBlock::kCellSize - 1);
  o.memory.max_column_shift = 1;
  // τ_r = 0.95 with this rule: 0.85 and 0.9 recognised wrong places on the
  // lateral pairs (precision 0.59-0.75, and 0.14-0.21 when the light also
  // changes); 0.95 made no false recognition on any validation pair; 1.0
  // halved the recognitions again (GardensPoint shifted day: 0 of 20).
  o.memory.recognition_threshold = 0.95;
  // The path rule (core/place_memory.h, MapConfig memory.path_threshold)
  // stays off: on the validation pairs τ_path 0.7 with a path of 3 places
  // and a two-thirds frame vote recognised more by night and by day at
  // precision >= 0.95 in every group, but on the report pairs it added
  // three false merges 0.5-0.7 m to the side (precision 0.96 -> 0.88;
  // docs/evaluation/path-rule.md). A map that wants the night recall can
  // set it.
  // A place the observing robot itself learned is recognised only with
  // some SVM vote (Σ_j w_j η_j >= 0.01), not by ρ alone: every traced false
  // merge across a sideways shift plus a change of light was the robot's
  // own place from 20-100 frames earlier, in the same light, at g = ρ just
  // above τ_r with η = 0. On the validation pairs 0.01 and 0.1 removed the
  // two false merges of aside + light v2 and no true recognition (the
  // smallest chosen); on fresh report sites 31-38 false merges 5 -> 2, true
  // 114 -> 114 (docs/evaluation/evidence-checks.md). A floor on every place
  // cost two thirds of the true recognitions to the side.
  o.memory.min_own_place_svm_votes = 0.01;
  // Bounded retraining (core/place_memory.h): the best-place rule reads no
  // internal-node model, so a budget changes no decision (the report pairs
  // decide identically at budgets -1, 0 and 32:
  // docs/evaluation/bounded-retraining.md) and bounds the slowest learn at
  // 10^5 places (2 605 SVMs, 475 ms -> 33 SVMs, 32 ms; BENCHMARKS.md). 32
  // keeps up with the ≈ 20 changed samples per learn there; 16 does not.
  // ResolveMapConfig turns it off for the tree walk, which would recognise
  // less.
  o.memory.node_retrain_budget = 32;
  // The band rule (MapConfig memory.band_threshold: sequence-verified
  // recognition): a place rules 1-2 decline is recognised when its frames
  // align along a SeqSLAM band with one candidate's stored frames, scoring
  // > 0.5 and beating every other candidate's band by 0.25, the band holding
  // half of its frames. Re-chosen with the floor above on the validation
  // pairs: smaller margins merged wrong places across a sideways shift plus
  // a change of light (23 false of 48 on sites 41-48 at 0.05); 0.25 made
  // none (+13 true over the map defaults). Reported once on fresh sites
  // 51-58: 125 + 0 -> 127 + 0; over every report pair 492 + 2 -> 507 + 2
  // (docs/evaluation/band-rule.md). Costs ~2 ms CPU per declined place.
  o.memory.band_threshold = 0.5;
  o.memory.band_margin = 0.25;
  o.memory.band_fraction = 0.5;
  o.DeriveLengths();
  return o;
}

}  // namespace topos
