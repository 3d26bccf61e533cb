#include "server/map_runtime.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/map_config.h"
#include "server/map_records.h"
#include "server/resource_names.h"

namespace topos::server {

MapRuntime::MapRuntime(std::string map_id, storage::MapStore* store)
    : map_id_(std::move(map_id)),
      name_(MapName(map_id_)),
      store_(store),
      watchers_(std::make_unique<MapWatchers>()),
      sessions_(std::make_unique<SessionAttachments>(map_id_)),
      parked_thumbnails_(std::make_unique<ParkedThumbnails>()) {}

absl::StatusOr<std::unique_ptr<MapRuntime>> MapRuntime::Load(const std::string& map_id,
                                                             storage::MapStore* store,
                                                             ServerMetrics* metrics) {
  auto runtime = std::unique_ptr<MapRuntime>(new MapRuntime(map_id, store));
  TOPOS_ASSIGN_OR_RETURN(topos::v1::Map map, store->GetMap(map_id));
  absl::StatusOr<MapPipeline> pipeline = MapPipelineOf(map);
  if (absl::IsInvalidArgument(pipeline.status())) {
    return absl::DataLossError(absl::StrCat("stored config of map ", map_id,
                                            " is invalid: ", pipeline.status().message()));
  }
  if (!pipeline.ok()) {
    return absl::Status(pipeline.status().code(),
                        absl::StrCat("map ", map_id, ": ", pipeline.status().message()));
  }
  runtime->options_ = std::move(pipeline->options);
  runtime->extractor_ = std::move(pipeline->extractor);
  runtime->decode_options_.working_width = runtime->options_.descriptor.working_width;
  TOPOS_ASSIGN_OR_RETURN(runtime->writer_,
                         MapWriter::Load(map_id, runtime->options_.memory, store, metrics));
  return runtime;
}

absl::StatusOr<std::optional<topos::v1::SessionRecord>> MapRuntime::LoadSession(
    const std::string& session_id) const {
  return records::ReadSession(store_, map_id_, session_id);
}

absl::StatusOr<std::vector<topos::v1::NavigateEvent>> MapRuntime::LoadSessionDecisions(
    const std::string& session_id, uint64_t after_id, uint64_t upto_id) const {
  return records::ReadSessionDecisions(store_, map_id_, SessionName(map_id_, session_id), after_id,
                                       upto_id);
}

absl::StatusOr<std::map<uint64_t, topos::v1::DetectorFrame>> MapRuntime::LoadSessionFrames(
    const std::string& session_id) const {
  return records::ReadSessionFrames(store_, map_id_, session_id);
}

absl::StatusOr<topos::v1::MapArchive> MapRuntime::Export() const {
  return store_->ExportMap(map_id_);
}

}  // namespace topos::server
