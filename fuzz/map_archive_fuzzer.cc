// A map as ImportMap receives it and as the server loads it back from its
// store: bytes parsed as topos.v1.MapArchive, the archive checks ImportMap
// makes (MapPipelineOf: the stored config and the descriptor fingerprint),
// then the records imported into a store and the map loaded as the server
// loads it (MapRuntime::Load: the memory header, place and tree-node
// records, the place events), its places listed in the full view (their
// thumbnail records), and every stored session resumed as RobotSession does
// (SessionRecord, its detector state, its frame records).
// This is every stored-record decoder of server/map_records.h, fed records
// nobody wrote.
//
// Invariants: nothing crashes or leaks; a map that loads can be exported.
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>

#include "core/place_detector.h"
#include "fuzz/in_memory_map_store.h"
#include "core/map_config.h"
#include "server/map_runtime.h"
#include "server/metrics.h"
#include "server/session_frames.h"
#include "topos/v1/map_archive.pb.h"

namespace {

void Check(bool condition) {
  if (!condition) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static topos::server::ServerMetrics* const metrics = new topos::server::ServerMetrics("fuzz");
  topos::v1::MapArchive archive;
  if (!archive.ParseFromArray(data, static_cast<int>(size))) return 0;
  if (!topos::MapPipelineOf(archive.map()).ok()) return 0;

  topos::fuzzing::InMemoryMapStore store;
  if (!store.ImportMap("fuzz", "maps/fuzz", archive).ok()) return 0;
  absl::StatusOr<std::unique_ptr<topos::server::MapRuntime>> runtime =
      topos::server::MapRuntime::Load("fuzz", &store, metrics);
  if (!runtime.ok()) return 0;
  Check((*runtime)->Export().ok());
  (void)(*runtime)->writer().ListPlaces(0, 1000, topos::v1::PLACE_VIEW_FULL);

  for (const topos::v1::MapRecord& record : archive.records()) {
    if (record.kind() != topos::v1::RECORD_KIND_SESSION) continue;
    if (record.key().find('/') != std::string::npos) continue;  // a frame record
    absl::StatusOr<std::optional<topos::v1::SessionRecord>> session =
        (*runtime)->LoadSession(record.key());
    if (!session.ok() || !session->has_value()) continue;
    topos::v1::PlaceDetectorState state;
    if (!state.ParseFromString((*session)->detector_state())) continue;
    auto frames = (*runtime)->LoadSessionFrames(record.key());
    if (!frames.ok()) continue;
    topos::server::SessionFrames session_frames(record.key());
    if (!session_frames.Join(*frames, &state).ok()) continue;
    (void)topos::PlaceDetector::FromProto((*runtime)->options().detector, state);
  }
  return 0;
}
