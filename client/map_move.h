// Moving a map from one Topos server to another (rebalancing a fleet's
// shards, draining a node; docs/scaling.md, "Moving a map").
//
// MoveMapBetweenServers is the whole move: the old server stops taking
// writes to the map (SetMapState MAP_STATE_MOVING: robots streaming into it
// get FAILED_PRECONDITION at their next frame, new sessions are refused,
// reads go on), the map is copied (ExportMap relayed chunk by chunk into
// ImportMap, then checked), and the old copy is left read-only or deleted.
// A copy that fails puts the old copy back in the state it had, so the map
// is never without a writable copy for longer than the attempt.
//
// CopyMapBetweenServers is the copy alone, for maps nobody writes.
//
// Thread-safe: each call uses its own channels.
#ifndef TOPOS_CLIENT_MAP_MOVE_H_
#define TOPOS_CLIENT_MAP_MOVE_H_

#include <chrono>
#include <string>

#include "absl/status/statusor.h"
#include "client/client_options.h"
#include "topos/v1/map.pb.h"

namespace topos::client {

// Exports `map_id` from `from` and imports it under the same id into `to`;
// returns the destination's Map. ALREADY_EXISTS when `to` already has the
// map; DATA_LOSS when the copy's place count or descriptor fingerprint
// differs from the source's. `options` (security, metadata) apply to both
// servers; transfer_timeout bounds the two streams together.
absl::StatusOr<v1::Map> CopyMapBetweenServers(const std::string& map_id, const std::string& from,
                                              const std::string& to,
                                              const ClientOptions& options = {});

// What becomes of the old server's copy once the map is on the new one.
enum class SourceAfterMove {
  // Kept, MAP_STATE_READ_ONLY: reads go on, writes are refused naming the
  // new server. The safe choice behind a proxy until it routes the map to
  // the new server: a robot reaching the old server then cannot create an
  // empty namesake there (CreateMap over it is refused too).
  kReadOnly,
  // Deleted once no robot's stream is attached to it any more.
  kDelete,
};

struct MoveOptions {
  // For both servers; rpc_timeout bounds each unary call, transfer_timeout
  // the copy.
  ClientOptions client;
  SourceAfterMove source_after = SourceAfterMove::kReadOnly;
  // kDelete: how long to wait for robots' streams on the old copy to end
  // (a stream ends at its next frame, or when its robot disconnects).
  std::chrono::milliseconds detach_wait{10000};
};

struct MoveResult {
  // The map on the new server.
  v1::Map moved;
  // True when the old copy was deleted; false when it is read-only (asked
  // for, or streams were still attached after detach_wait).
  bool source_deleted = false;
};

// Moves `map_id` from `from` to `to` as the header says. Errors: those of
// SetMapState on `from` (NOT_FOUND; FAILED_PRECONDITION when the map is
// moving already), of CopyMapBetweenServers (the old copy is then back in
// its earlier state; if even that failed, the message says so and the map
// is still MAP_STATE_MOVING there), and of the final SetMapState.
absl::StatusOr<MoveResult> MoveMapBetweenServers(const std::string& map_id,
                                                 const std::string& from, const std::string& to,
                                                 const MoveOptions& options = {});

}  // namespace topos::client

#endif  // TOPOS_CLIENT_MAP_MOVE_H_
