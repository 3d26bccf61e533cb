#include "server/map_registry.h"

#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "base/field_status.h"
#include "base/status_macros.h"
#include "core/bubble_descriptor.h"
#include "core/map_config.h"
#include "google/protobuf/util/time_util.h"
#include "server/map_state.h"

namespace topos::server {

absl::StatusOr<topos::v1::Map> MapRegistry::Create(const std::string& map_id,
                                                   const topos::v1::Map& map,
                                                   const std::string& request_id) {
  if (!IsValidMapId(map_id)) {
    return InvalidField("map_id", "must match [a-z][a-z0-9-]{0,62}");
  }
  if (request_id.size() > 64) return InvalidField("request_id", "must be at most 64 characters");
  if (map.display_name().size() > 256) {
    return InvalidField("map.display_name", "must be at most 256 bytes");
  }
  if (!request_id.empty()) {
    TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> earlier,
                           store_->FindMapByRequestId(request_id));
    if (earlier.has_value()) return store_->GetMap(*earlier);
  }
  TOPOS_ASSIGN_OR_RETURN(PipelineOptions settings, ResolveMapConfig(map.config()));
  absl::StatusOr<std::unique_ptr<BubbleDescriptor>> extractor =
      BubbleDescriptor::Create(settings.descriptor);
  if (!extractor.ok()) {
    return InvalidField("map.config", std::string(extractor.status().message()));
  }
  topos::v1::Map stored;
  stored.set_name(MapName(map_id));
  stored.set_display_name(map.display_name());
  *stored.mutable_config() = ResolvedConfig(settings);
  stored.set_descriptor_fingerprint((*extractor)->fingerprint());
  *stored.mutable_create_time() = google::protobuf::util::TimeUtil::GetCurrentTime();
  stored.set_state(topos::v1::MAP_STATE_ACTIVE);
  absl::Status created = store_->CreateMap(map_id, stored, request_id);
  if (absl::IsAlreadyExists(created)) {
    // A map that takes no writes says why, so a robot's GetOrCreateMap on
    // the old server of a move learns where the map went.
    if (absl::StatusOr<topos::v1::Map> existing = store_->GetMap(map_id); existing.ok()) {
      TOPOS_RETURN_IF_ERROR(CheckTakesWrites(*existing));
    }
  }
  TOPOS_RETURN_IF_ERROR(created);
  return stored;
}

absl::StatusOr<std::shared_ptr<MapRuntime>> MapRegistry::Get(const std::string& map_id) {
  {
    absl::MutexLock lock(&mutex_);
    if (auto it = runtimes_.find(map_id); it != runtimes_.end()) return it->second;
  }
  absl::MutexLock load_lock(&load_mutex_);
  {
    absl::MutexLock lock(&mutex_);
    if (auto it = runtimes_.find(map_id); it != runtimes_.end()) return it->second;
  }
  TOPOS_ASSIGN_OR_RETURN(std::unique_ptr<MapRuntime> loaded,
                         MapRuntime::Load(map_id, store_, metrics_));
  std::shared_ptr<MapRuntime> runtime(std::move(loaded));
  absl::MutexLock lock(&mutex_);
  runtimes_[map_id] = runtime;
  return runtime;
}

absl::StatusOr<topos::v1::Map> MapRegistry::SetState(const std::string& map_id,
                                                     topos::v1::MapState state,
                                                     const std::string& reason) {
  TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<MapRuntime> runtime, Get(map_id));
  return runtime->writer().SetState(state, reason);
}

absl::Status MapRegistry::Delete(const std::string& map_id) {
  absl::MutexLock load_lock(&load_mutex_);
  // The state of a loaded map is its writer's; SetState writes it to the
  // store before returning, so the stored one is as current.
  if (absl::StatusOr<topos::v1::Map> stored = store_->GetMap(map_id); stored.ok()) {
    TOPOS_RETURN_IF_ERROR(CheckDeletable(*stored));
  }
  std::shared_ptr<MapRuntime> runtime;
  {
    absl::MutexLock lock(&mutex_);
    if (auto it = runtimes_.find(map_id); it != runtimes_.end()) {
      TOPOS_RETURN_IF_ERROR(it->second->sessions().MarkDeletedIfIdle());
      runtime = std::move(it->second);
      runtimes_.erase(it);
    }
  }
  absl::Status deleted = store_->DeleteMap(map_id);
  if (runtime != nullptr) {
    // The runtime is out of the registry either way, so its watchers would
    // never see another event: end them now.
    runtime->watchers().End(
        deleted.ok() ? absl::NotFoundError(absl::StrCat("map maps/", map_id, " was deleted"))
                     : absl::AbortedError(absl::StrCat(
                           "map maps/", map_id, " is being deleted; watch again if it remains")));
  }
  return deleted;
}

void MapRegistry::EndAllWatchers(const absl::Status& why) {
  std::vector<std::shared_ptr<MapRuntime>> runtimes;
  {
    absl::MutexLock lock(&mutex_);
    for (const auto& [id, runtime] : runtimes_) runtimes.push_back(runtime);
  }
  for (const auto& runtime : runtimes) runtime->watchers().End(why);
}

void MapRegistry::Evict(const std::string& map_id) {
  absl::MutexLock lock(&mutex_);
  runtimes_.erase(map_id);
}

}  // namespace topos::server
