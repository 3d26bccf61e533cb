// MapSettings: a map's topos.v1.MapConfig resolved into the core options it
// stands for (descriptor, detector, memory), with the map defaults of
// core/pipeline_options.h for every unset field.
//
// Pure functions over value types; thread-safe.
#ifndef TOPOS_SERVER_MAP_SETTINGS_H_
#define TOPOS_SERVER_MAP_SETTINGS_H_

#include "absl/status/statusor.h"
#include "core/pipeline_options.h"
#include "topos/v1/map.pb.h"

namespace topos::server {

using MapSettings = topos::PipelineOptions;

// Resolves and validates `config`. INVALID_ARGUMENT naming the offending
// field under "map.config." (e.g. "map.config.detector.min_place_frames").
absl::StatusOr<MapSettings> ResolveMapConfig(const topos::v1::MapConfig& config);

// ResolveMapConfig for a config that ResolvedConfig wrote (a stored map, an
// exported archive): such a config without descriptor_config.gradient_block
// was stored before the block existed, so it means the bubbles alone (the
// map default for a new map is the opposite).
absl::StatusOr<MapSettings> ResolveStoredMapConfig(const topos::v1::MapConfig& config);

// The config with every field set to the value `settings` use, so a stored
// map says exactly how it was configured even if defaults change later.
topos::v1::MapConfig ResolvedConfig(const MapSettings& settings);

}  // namespace topos::server

#endif  // TOPOS_SERVER_MAP_SETTINGS_H_
