#include "server/map_state.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "base/field_status.h"

namespace topos::server {
namespace {

bool TakesWrites(topos::v1::MapState state) {
  return state == topos::v1::MAP_STATE_UNSPECIFIED || state == topos::v1::MAP_STATE_ACTIVE;
}

std::string Describe(const topos::v1::Map& map) {
  std::string out = absl::StrCat("map ", map.name(), map.state() == topos::v1::MAP_STATE_MOVING
                                                         ? " is being moved off this server"
                                                         : " is read-only on this server");
  if (!map.state_reason().empty()) absl::StrAppend(&out, " (", map.state_reason(), ")");
  return out;
}

}  // namespace

absl::Status CheckTakesWrites(const topos::v1::Map& map) {
  if (TakesWrites(map.state())) return absl::OkStatus();
  return absl::FailedPreconditionError(
      absl::StrCat(Describe(map), ": it takes no writes here; reads go on"));
}

absl::Status CheckDeletable(const topos::v1::Map& map) {
  if (map.state() != topos::v1::MAP_STATE_MOVING) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat(
      Describe(map), ": it cannot be deleted until the move ends (SetMapState to ",
      "MAP_STATE_READ_ONLY or MAP_STATE_ACTIVE)"));
}

absl::Status CheckStateChange(const topos::v1::Map& map, topos::v1::MapState state,
                              const std::string& reason) {
  if (state == topos::v1::MAP_STATE_UNSPECIFIED || !topos::v1::MapState_IsValid(state)) {
    return InvalidField("state", "must be MAP_STATE_ACTIVE, MAP_STATE_MOVING or MAP_STATE_READ_ONLY");
  }
  if (reason.size() > 256) return InvalidField("reason", "must be at most 256 bytes");
  if (state == topos::v1::MAP_STATE_MOVING && map.state() == topos::v1::MAP_STATE_MOVING) {
    return absl::FailedPreconditionError(absl::StrCat(
        Describe(map), " already: one move at a time (if that move died, set the map ",
        "MAP_STATE_ACTIVE or MAP_STATE_READ_ONLY first)"));
  }
  return absl::OkStatus();
}

}  // namespace topos::server
