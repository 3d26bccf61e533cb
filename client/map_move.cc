#include "client/map_move.h"

#include <memory>
#include <thread>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "client/navigation_client.h"
#include "client/server_channels.h"
#include "grpcpp/grpcpp.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::client {
namespace {

using Clock = std::chrono::system_clock;

absl::Status Prefixed(const std::string& what, const absl::Status& s) {
  return absl::Status(s.code(), absl::StrCat(what, ": ", s.message()));
}

}  // namespace

absl::StatusOr<v1::Map> CopyMapBetweenServers(const std::string& map_id, const std::string& from,
                                              const std::string& to,
                                              const ClientOptions& options) {
  TOPOS_ASSIGN_OR_RETURN(auto source, ServerChannels::Create({from}, options));
  TOPOS_ASSIGN_OR_RETURN(auto destination, ServerChannels::Create({to}, options));
  const auto deadline = Clock::now() + options.transfer_timeout;
  TOPOS_ASSIGN_OR_RETURN(ServerChannels::Endpoint * exporter, source->Connect(deadline));
  TOPOS_ASSIGN_OR_RETURN(ServerChannels::Endpoint * importer_end, destination->Connect(deadline));

  auto export_context = source->NewContext(deadline, map_id);
  v1::ExportMapRequest export_request;
  export_request.set_name(absl::StrCat("maps/", map_id));
  auto exported = exporter->topos->ExportMap(export_context.get(), export_request);

  auto import_context = destination->NewContext(deadline, map_id);
  v1::Map imported;
  auto importer = importer_end->topos->ImportMap(import_context.get(), &imported);
  v1::ImportMapRequest first;
  first.mutable_target()->set_map_id(map_id);
  bool writing = importer->Write(first);

  // Relay chunk by chunk: the archive is never held whole here.
  v1::Map source_map;
  v1::ImportMapRequest relay;
  while (exported->Read(relay.mutable_chunk())) {
    if (relay.chunk().has_header()) source_map = relay.chunk().header().map();
    if (writing) writing = importer->Write(relay);
  }
  const grpc::Status export_status = exported->Finish();
  if (!export_status.ok()) {
    import_context->TryCancel();
    importer->Finish();
    return Prefixed(absl::StrCat("ExportMap from ", from), ToAbsl(export_status));
  }
  importer->WritesDone();
  const grpc::Status import_status = importer->Finish();
  if (!import_status.ok()) {
    return Prefixed(absl::StrCat("ImportMap into ", to), ToAbsl(import_status));
  }

  if (imported.place_count() != source_map.place_count() ||
      imported.descriptor_fingerprint() != source_map.descriptor_fingerprint()) {
    return absl::DataLossError(
        absl::StrCat("maps/", map_id, " on ", to, " has ", imported.place_count(),
                     " places (fingerprint ", imported.descriptor_fingerprint(), "), the source ",
                     source_map.place_count(), " (", source_map.descriptor_fingerprint(), ")"));
  }
  return imported;
}

absl::StatusOr<MoveResult> MoveMapBetweenServers(const std::string& map_id,
                                                 const std::string& from, const std::string& to,
                                                 const MoveOptions& options) {
  TOPOS_ASSIGN_OR_RETURN(auto source, NavigationClient::Create(from, options.client));
  const std::string on_source = absl::StrCat("maps/", map_id, " on ", from);

  TOPOS_ASSIGN_OR_RETURN(v1::Map before, source->GetMap(map_id));
  // From here on the source takes no writes, so the export (a snapshot
  // taken after this returned) holds everything the map will ever take
  // there: nothing acknowledged to a robot is left behind.
  absl::StatusOr<v1::Map> moving =
      source->SetMapState(map_id, v1::MAP_STATE_MOVING, absl::StrCat("moving to ", to));
  if (!moving.ok()) return Prefixed(absl::StrCat("SetMapState of ", on_source), moving.status());

  absl::StatusOr<v1::Map> copy = CopyMapBetweenServers(map_id, from, to, options.client);
  if (!copy.ok()) {
    // Undo: the map goes back to taking writes (or to what it was) there.
    const v1::MapState earlier = before.state() == v1::MAP_STATE_UNSPECIFIED
                                     ? v1::MAP_STATE_ACTIVE
                                     : before.state();
    absl::StatusOr<v1::Map> restored =
        source->SetMapState(map_id, earlier, before.state_reason());
    if (!restored.ok()) {
      return absl::Status(
          copy.status().code(),
          absl::StrCat(copy.status().message(), "; and ", on_source,
                       " could not be put back to ", v1::MapState_Name(earlier), " (",
                       restored.status().message(), "): it is still MAP_STATE_MOVING there"));
    }
    return copy.status();
  }

  MoveResult result;
  result.moved = *std::move(copy);
  absl::StatusOr<v1::Map> read_only =
      source->SetMapState(map_id, v1::MAP_STATE_READ_ONLY, absl::StrCat("moved to ", to));
  if (!read_only.ok()) {
    return Prefixed(absl::StrCat("the map is on ", to, ", but SetMapState of ", on_source),
                    read_only.status());
  }
  if (options.source_after == SourceAfterMove::kReadOnly) return result;

  // Robots' streams attached to the old copy end at their next frame (or
  // when they disconnect); DeleteMap refuses until then.
  const auto give_up = std::chrono::steady_clock::now() + options.detach_wait;
  while (true) {
    absl::Status deleted = source->DeleteMap(map_id);
    if (deleted.ok()) {
      result.source_deleted = true;
      return result;
    }
    if (!absl::IsFailedPrecondition(deleted)) {
      return Prefixed(absl::StrCat("the map is on ", to, ", but DeleteMap of ", on_source),
                      deleted);
    }
    // Streams still attached after detach_wait: the old copy stays read-only.
    if (std::chrono::steady_clock::now() >= give_up) return result;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

}  // namespace topos::client
