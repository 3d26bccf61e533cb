// PlaceResource: a learned place of the memory as the API shows it
// (topos.v1.Place), with what the map's event log adds to it.
//
// Pure functions and value types; thread-safe.
#ifndef TOPOS_SERVER_PLACE_VIEWS_H_
#define TOPOS_SERVER_PLACE_VIEWS_H_

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/place_memory.h"
#include "google/protobuf/timestamp.pb.h"
#include "topos/v1/place.pb.h"

namespace topos::server {

// What the event log knows of a place.
struct PlaceStats {
  int64_t recognitions = 0;
  // The time of its PlaceLearned event, if that is stored.
  std::optional<google::protobuf::Timestamp> learn_time;
};

// A place of ListPlaces with its id.
struct ListedPlace {
  uint64_t id = 0;
  topos::v1::Place place;
};

// Keeps the longest prefix of `places` (a page in id order) whose serialized
// sizes add up to at most `max_bytes`, and at least one place, so a page of
// full-view places (means and thumbnails) fits a client's receive limit.
// True when it dropped any.
bool TrimToPageBytes(std::vector<ListedPlace>* places, size_t max_bytes);

// `place` of map `map_id`. PLACE_VIEW_BASIC leaves out the means and the
// member frames; PLACE_VIEW_FULL has them. Robots in name order.
topos::v1::Place PlaceResource(const std::string& map_id, const LearnedPlace& place,
                               const PlaceStats& stats, topos::v1::PlaceView view);

}  // namespace topos::server

#endif  // TOPOS_SERVER_PLACE_VIEWS_H_
