// Map states (topos.v1.MapState): whether this server's copy of a map takes
// writes. A map stops taking them while it is copied to another server and,
// if its owner wants, after (docs/scaling.md, "Moving a map"). The one place
// that says which states refuse what and words the refusals.
//
// Pure functions; thread-safe.
#ifndef TOPOS_SERVER_MAP_STATE_H_
#define TOPOS_SERVER_MAP_STATE_H_

#include "absl/status/status.h"
#include "topos/v1/map.pb.h"

namespace topos::server {

// OK while `map` takes writes (active, or stored before states existed);
// otherwise FAILED_PRECONDITION naming the map, its state and its reason.
absl::Status CheckTakesWrites(const topos::v1::Map& map);

// OK unless `map` is moving: DeleteMap waits for the move to end (a
// read-only map may be deleted).
absl::Status CheckDeletable(const topos::v1::Map& map);

// OK when `map` may go to `state` (SetMapStateRequest): INVALID_ARGUMENT
// naming `state` for MAP_STATE_UNSPECIFIED or an unknown value, and
// `reason` past 256 bytes; FAILED_PRECONDITION for a second move.
absl::Status CheckStateChange(const topos::v1::Map& map, topos::v1::MapState state,
                              const std::string& reason);

}  // namespace topos::server

#endif  // TOPOS_SERVER_MAP_STATE_H_
