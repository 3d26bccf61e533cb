// PipelineOptions <-> topos.v1.MapConfig: a map's config resolved into the
// core options it stands for (descriptor, detector, memory), with the map
// defaults of core/pipeline_options.h for every unset field, and back.
//
// Beside the *_state.cc files (core <-> proto for detector and memory state)
// so every tool that reads a MapConfig — the server, the evaluation harness,
// the load generator — resolves it the same way without the server.
//
// Pure functions over value types; thread-safe.
#ifndef TOPOS_CORE_MAP_CONFIG_H_
#define TOPOS_CORE_MAP_CONFIG_H_

#include <memory>

#include "absl/status/statusor.h"
#include "core/descriptor_extractor.h"
#include "core/pipeline_options.h"
#include "topos/v1/map.pb.h"

namespace topos {

// Resolves and validates `config`. INVALID_ARGUMENT naming the offending
// field under "map.config." (e.g. "map.config.detector.min_place_frames"),
// with the field path as payload (base/field_status.h).
absl::StatusOr<PipelineOptions> ResolveMapConfig(const topos::v1::MapConfig& config);

// ResolveMapConfig for a config that ResolvedConfig wrote (a stored map, an
// exported archive): such a config without descriptor_config.gradient_block
// was stored before the block existed, so it means the bubbles alone (the
// map default for a new map is the opposite). Likewise every later field:
// a stored config without it means what the code did before the field
// existed (the coherency detector, the tree walk, rigid ρ, the path and
// band rules off, no floor on the robot's own places), never today's map
// default, so a stored map's decisions do not change under it.
absl::StatusOr<PipelineOptions> ResolveStoredMapConfig(const topos::v1::MapConfig& config);

// The config with every field set to the value `options` use, so a stored
// map says exactly how it was configured even if defaults change later.
topos::v1::MapConfig ResolvedConfig(const PipelineOptions& options);

// What a stored map (or an imported archive's map) computes with: its
// resolved options and the extractor that made its descriptors.
struct MapPipeline {
  PipelineOptions options;
  std::unique_ptr<DescriptorExtractor> extractor;
};

// The pipeline of `map`: ResolveStoredMapConfig(map.config()) (its
// INVALID_ARGUMENT passed on), the extractor, and FAILED_PRECONDITION when
// the extractor's fingerprint is not map.descriptor_fingerprint(): the
// descriptor code or filter bank changed since the map was made, so its
// places are not comparable with what this build computes.
absl::StatusOr<MapPipeline> MapPipelineOf(const topos::v1::Map& map);

}  // namespace topos

#endif  // TOPOS_CORE_MAP_CONFIG_H_
