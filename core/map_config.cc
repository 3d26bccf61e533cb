#include "core/map_config.h"

#include <cmath>
#include <limits>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/field_status.h"
#include "base/status_macros.h"
#include "core/bubble_descriptor.h"

namespace topos {
namespace {

absl::StatusOr<topos::IlluminationMethod> FromProto(topos::v1::IlluminationMethod method) {
  switch (method) {
    case topos::v1::ILLUMINATION_METHOD_ADAPTIVE_GAMMA:
      return topos::IlluminationMethod::kAdaptiveGamma;
    case topos::v1::ILLUMINATION_METHOD_NONE:
      return topos::IlluminationMethod::kNone;
    case topos::v1::ILLUMINATION_METHOD_HISTOGRAM_EQUALIZATION:
      return topos::IlluminationMethod::kHistogramEqualization;
    case topos::v1::ILLUMINATION_METHOD_GAMMA_DCT:
      return topos::IlluminationMethod::kGammaDct;
    case topos::v1::ILLUMINATION_METHOD_CAMERA_MODEL:
      return topos::IlluminationMethod::kCameraModel;
    case topos::v1::ILLUMINATION_METHOD_WIENER:
      return topos::IlluminationMethod::kWiener;
    default:
      return InvalidField("map.config.illumination.method", "unknown illumination method");
  }
}

topos::v1::IlluminationMethod ToProto(topos::IlluminationMethod method) {
  switch (method) {
    case topos::IlluminationMethod::kNone:
      return topos::v1::ILLUMINATION_METHOD_NONE;
    case topos::IlluminationMethod::kHistogramEqualization:
      return topos::v1::ILLUMINATION_METHOD_HISTOGRAM_EQUALIZATION;
    case topos::IlluminationMethod::kGammaDct:
      return topos::v1::ILLUMINATION_METHOD_GAMMA_DCT;
    case topos::IlluminationMethod::kCameraModel:
      return topos::v1::ILLUMINATION_METHOD_CAMERA_MODEL;
    case topos::IlluminationMethod::kWiener:
      return topos::v1::ILLUMINATION_METHOD_WIENER;
    case topos::IlluminationMethod::kAdaptiveGamma:
      return topos::v1::ILLUMINATION_METHOD_ADAPTIVE_GAMMA;
  }
  return topos::v1::ILLUMINATION_METHOD_UNSPECIFIED;
}

// Core Validate() messages name the core field; prefix the config section so
// the client sees where to look.
absl::Status Section(const absl::Status& status, const std::string& section) {
  if (status.ok()) return status;
  return InvalidField(section, std::string(status.message()));
}

}  // namespace

absl::StatusOr<PipelineOptions> ResolveMapConfig(const topos::v1::MapConfig& config) {
  PipelineOptions settings = DefaultPipelineOptions();
  if (config.descriptor_config().has_gradient_block()) {
    settings.descriptor.gradient_block = config.descriptor_config().gradient_block();
  }
  settings.DeriveLengths();
  if (!settings.descriptor.gradient_block) {
    // The default sideways shift is over the gradient block's columns; the
    // bubbles alone have none (their harmonics are pan-invariant already).
    settings.memory.view_column_length = 0;
    settings.memory.max_column_shift = 0;
  }
  const topos::v1::IlluminationConfig& ill = config.illumination();
  IlluminationOptions& io = settings.descriptor.illumination;
  if (ill.method() != topos::v1::ILLUMINATION_METHOD_UNSPECIFIED) {
    absl::StatusOr<topos::IlluminationMethod> method = FromProto(ill.method());
    if (!method.ok()) return method.status();
    io.method = *method;
  }
  if (ill.has_gdct_gamma()) io.gdct_gamma = ill.gdct_gamma();
  if (ill.has_gdct_low_frequencies()) io.gdct_low_frequencies = ill.gdct_low_frequencies();
  if (ill.has_gdct_low_frequency_scale()) {
    io.gdct_low_frequency_scale = ill.gdct_low_frequency_scale();
  }
  if (ill.has_gdct_mean()) io.gdct_mean = ill.gdct_mean();
  if (ill.has_camera_alpha()) io.camera_alpha = ill.camera_alpha();
  if (ill.has_wiener_zeta()) io.wiener_zeta = ill.wiener_zeta();
  if (ill.has_ag_gamma0()) io.ag_gamma0 = ill.ag_gamma0();
  if (ill.has_ag_delta_gamma()) io.ag_delta_gamma = ill.ag_delta_gamma();
  if (ill.has_ag_neighbourhood_radius()) {
    io.ag_neighbourhood_radius = ill.ag_neighbourhood_radius();
  }

  const topos::v1::CameraGeometry& camera = config.camera();
  if (camera.has_focal_length_pixels()) {
    settings.descriptor.focal_length_px = camera.focal_length_pixels();
  }
  if (camera.has_reference_width()) settings.descriptor.reference_width = camera.reference_width();
  if (camera.has_working_width()) settings.descriptor.working_width = camera.working_width();
  if (absl::Status s = settings.descriptor.Validate(); !s.ok()) {
    return Section(s, "map.config.illumination/camera");
  }

  const topos::v1::DetectorConfig& det = config.detector();
  PlaceDetectorOptions& d = settings.detector;
  if (det.has_min_window_length()) d.min_window_length = det.min_window_length();
  if (det.has_window_close_length()) d.window_close_length = det.window_close_length();
  if (det.has_min_place_frames()) d.min_place_frames = det.min_place_frames();
  if (det.has_intensity_coherency_threshold()) {
    d.intensity_coherency_threshold = det.intensity_coherency_threshold();
  }
  if (det.has_hue_coherency_threshold()) d.hue_coherency_threshold = det.hue_coherency_threshold();
  if (det.has_min_value_mean()) d.min_value_mean = det.min_value_mean();
  if (det.has_min_value_variance()) d.min_value_variance = det.min_value_variance();
  switch (det.segmentation()) {
    case topos::v1::SEGMENTATION_UNSPECIFIED:
      break;
    case topos::v1::SEGMENTATION_COHERENCY:
      d.segmentation = Segmentation::kCoherency;
      break;
    case topos::v1::SEGMENTATION_VIEW_CHANGE:
      d.segmentation = Segmentation::kViewChange;
      break;
    default:
      return InvalidField("map.config.detector.segmentation",
                        absl::StrCat("map.config.detector.segmentation = ", det.segmentation(),
                                     " is not a segmentation"));
  }
  if (det.has_change_window()) d.change_window = det.change_window();
  if (det.has_change_threshold()) d.change_threshold = det.change_threshold();
  if (det.has_stream_mean_prior_frames()) {
    d.stream_mean_prior_frames = det.stream_mean_prior_frames();
  }
  const topos::v1::MemoryConfig& mem = config.memory();
  if (mem.has_min_subplace_size()) d.max_outlier_cluster_size = mem.min_subplace_size();
  if (absl::Status s = d.Validate(); !s.ok()) return Section(s, "map.config.detector");

  PlaceMemoryOptions& m = settings.memory;
  if (mem.has_recognition_threshold()) m.recognition_threshold = mem.recognition_threshold();
  if (mem.has_min_places_before_recognition()) {
    m.min_places_for_recognition = mem.min_places_before_recognition();
  }
  if (mem.has_svm_nu()) m.svm.nu = mem.svm_nu();
  if (mem.has_svm_gamma()) m.svm.gamma = mem.svm_gamma();
  switch (mem.recognition_rule()) {
    case topos::v1::RECOGNITION_RULE_UNSPECIFIED:
      break;
    case topos::v1::RECOGNITION_RULE_TREE_WALK:
      m.rule = RecognitionRule::kTreeWalk;
      break;
    case topos::v1::RECOGNITION_RULE_BEST_PLACE:
      m.rule = RecognitionRule::kBestPlace;
      break;
    default:
      return InvalidField("map.config.memory.recognition_rule",
                        absl::StrCat("map.config.memory.recognition_rule = ",
                                     mem.recognition_rule(), " is not a rule"));
  }
  if (mem.has_recognition_margin()) m.recognition_margin = mem.recognition_margin();
  if (mem.has_sequence_margin()) m.sequence_margin = mem.sequence_margin();
  if (mem.has_sequence_hops()) m.sequence_hops = mem.sequence_hops();
  if (mem.has_view_column_length()) m.view_column_length = mem.view_column_length();
  if (mem.has_max_column_shift()) m.max_column_shift = mem.max_column_shift();
  if (mem.has_path_threshold()) m.path_threshold = mem.path_threshold();
  if (mem.has_path_length()) m.path_length = mem.path_length();
  if (mem.has_path_vote_fraction()) m.path_vote_fraction = mem.path_vote_fraction();
  if (mem.has_band_threshold()) m.band_threshold = mem.band_threshold();
  if (mem.has_band_margin()) m.band_margin = mem.band_margin();
  if (mem.has_band_fraction()) m.band_fraction = mem.band_fraction();
  if (mem.has_min_own_place_svm_votes()) {
    const double votes = mem.min_own_place_svm_votes();
    if (!(votes >= 0.0 && votes <= 1.0)) {
      return InvalidField("map.config.memory.min_own_place_svm_votes",
                          absl::StrCat("map.config.memory.min_own_place_svm_votes = ", votes,
                                       " is not in [0, 1]"));
    }
    m.min_own_place_svm_votes = votes;
  }
  // Bounded retraining changes no decision of the best-place rule only; the
  // tree walk retrains every changed node at once (core/place_memory.h).
  if (m.rule == RecognitionRule::kTreeWalk) m.node_retrain_budget = -1;
  if (absl::Status s = m.Validate(); !s.ok()) return Section(s, "map.config.memory");
  if (absl::Status s = settings.Validate(); !s.ok()) return Section(s, "map.config");
  return settings;
}

absl::StatusOr<PipelineOptions> ResolveStoredMapConfig(const topos::v1::MapConfig& config) {
  // Fields a config stored before they existed leaves unset mean what the
  // code did then, not today's map defaults.
  topos::v1::MapConfig old = config;
  if (!config.descriptor_config().has_gradient_block()) {
    old.mutable_descriptor_config()->set_gradient_block(false);
  }
  if (!config.detector().has_segmentation()) {
    old.mutable_detector()->set_segmentation(topos::v1::SEGMENTATION_COHERENCY);
    old.mutable_detector()->set_stream_mean_prior_frames(0);
  }
  if (!config.memory().has_recognition_rule()) {
    old.mutable_memory()->set_recognition_rule(topos::v1::RECOGNITION_RULE_TREE_WALK);
    old.mutable_memory()->set_view_column_length(0);
    old.mutable_memory()->set_max_column_shift(0);
  }
  // ResolvedConfig leaves the path rule's threshold out when the rule is off.
  if (!config.memory().has_path_threshold()) {
    old.mutable_memory()->set_path_threshold(std::numeric_limits<double>::infinity());
  }
  if (!config.memory().has_band_threshold()) {
    old.mutable_memory()->set_band_threshold(std::numeric_limits<double>::infinity());
  }
  // The own-place floor: off, so a map made before it keeps its decisions.
  if (!config.memory().has_min_own_place_svm_votes()) {
    old.mutable_memory()->set_min_own_place_svm_votes(0.0);
  }
  return ResolveMapConfig(old);
}

topos::v1::MapConfig ResolvedConfig(const PipelineOptions& settings) {
  topos::v1::MapConfig config;
  config.mutable_descriptor_config()->set_gradient_block(settings.descriptor.gradient_block);
  const IlluminationOptions& io = settings.descriptor.illumination;
  topos::v1::IlluminationConfig* ill = config.mutable_illumination();
  ill->set_method(ToProto(io.method));
  ill->set_gdct_gamma(io.gdct_gamma);
  ill->set_gdct_low_frequencies(io.gdct_low_frequencies);
  ill->set_gdct_low_frequency_scale(io.gdct_low_frequency_scale);
  ill->set_gdct_mean(io.gdct_mean);
  ill->set_camera_alpha(io.camera_alpha);
  ill->set_wiener_zeta(io.wiener_zeta);
  ill->set_ag_gamma0(io.ag_gamma0);
  ill->set_ag_delta_gamma(io.ag_delta_gamma);
  ill->set_ag_neighbourhood_radius(io.ag_neighbourhood_radius);
  topos::v1::CameraGeometry* camera = config.mutable_camera();
  camera->set_focal_length_pixels(settings.descriptor.focal_length_px);
  camera->set_reference_width(settings.descriptor.reference_width);
  camera->set_working_width(settings.descriptor.working_width);
  const PlaceDetectorOptions& d = settings.detector;
  topos::v1::DetectorConfig* det = config.mutable_detector();
  det->set_min_window_length(d.min_window_length);
  det->set_window_close_length(d.window_close_length);
  det->set_min_place_frames(d.min_place_frames);
  det->set_intensity_coherency_threshold(d.intensity_coherency_threshold);
  det->set_hue_coherency_threshold(d.hue_coherency_threshold);
  det->set_min_value_mean(d.min_value_mean);
  det->set_min_value_variance(d.min_value_variance);
  det->set_segmentation(d.segmentation == Segmentation::kViewChange
                            ? topos::v1::SEGMENTATION_VIEW_CHANGE
                            : topos::v1::SEGMENTATION_COHERENCY);
  det->set_change_window(d.change_window);
  det->set_change_threshold(d.change_threshold);
  det->set_stream_mean_prior_frames(d.stream_mean_prior_frames);
  topos::v1::MemoryConfig* mem = config.mutable_memory();
  mem->set_recognition_threshold(settings.memory.recognition_threshold);
  mem->set_min_places_before_recognition(settings.memory.min_places_for_recognition);
  mem->set_min_subplace_size(d.max_outlier_cluster_size);
  mem->set_svm_nu(settings.memory.svm.nu);
  mem->set_svm_gamma(settings.memory.svm.gamma);
  const PlaceMemoryOptions& m = settings.memory;
  mem->set_recognition_rule(m.rule == RecognitionRule::kBestPlace
                                ? topos::v1::RECOGNITION_RULE_BEST_PLACE
                                : topos::v1::RECOGNITION_RULE_TREE_WALK);
  mem->set_recognition_margin(m.recognition_margin);
  mem->set_sequence_margin(m.sequence_margin);
  mem->set_sequence_hops(m.sequence_hops);
  mem->set_view_column_length(m.view_column_length);
  mem->set_max_column_shift(m.max_column_shift);
  mem->set_min_own_place_svm_votes(m.min_own_place_svm_votes);
  if (std::isfinite(m.path_threshold)) {
    mem->set_path_threshold(m.path_threshold);
    mem->set_path_length(m.path_length);
    mem->set_path_vote_fraction(m.path_vote_fraction);
  }
  // Like the path rule's, the band rule's fields are stored only when on.
  if (std::isfinite(m.band_threshold)) {
    mem->set_band_threshold(m.band_threshold);
    mem->set_band_margin(m.band_margin);
    mem->set_band_fraction(m.band_fraction);
  }
  return config;
}

absl::StatusOr<MapPipeline> MapPipelineOf(const topos::v1::Map& map) {
  MapPipeline pipeline;
  TOPOS_ASSIGN_OR_RETURN(pipeline.options, ResolveStoredMapConfig(map.config()));
  TOPOS_ASSIGN_OR_RETURN(pipeline.extractor, BubbleDescriptor::Create(pipeline.options.descriptor));
  if (pipeline.extractor->fingerprint() != map.descriptor_fingerprint()) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the map's descriptors have fingerprint %016x; this build computes %016x for its config "
        "(the descriptor code or filter bank changed), so its places cannot be compared with new "
        "frames",
        map.descriptor_fingerprint(), pipeline.extractor->fingerprint()));
  }
  return pipeline;
}

}  // namespace topos
