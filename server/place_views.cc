#include "server/place_views.h"

#include <algorithm>
#include <utility>
#include <vector>

#include "server/resource_names.h"

namespace topos::server {

bool TrimToPageBytes(std::vector<ListedPlace>* places, size_t max_bytes) {
  size_t bytes = 0, kept = 0;
  for (; kept < places->size(); ++kept) {
    bytes += (*places)[kept].place.ByteSizeLong();
    if (kept > 0 && bytes > max_bytes) break;
  }
  if (kept == places->size()) return false;
  places->resize(kept);
  return true;
}

topos::v1::Place PlaceResource(const std::string& map_id, const LearnedPlace& place,
                               const PlaceStats& stats, topos::v1::PlaceView view) {
  const bool full = view == topos::v1::PLACE_VIEW_FULL;
  topos::v1::Place out;
  out.set_name(PlaceName(map_id, place.id));
  out.set_member_count(place.frame_count());
  out.set_recognition_count(stats.recognitions);
  for (size_t i = 0; i < place.subplaces.size(); ++i) {
    auto* subplace = out.add_subplaces();
    subplace->set_index(static_cast<int>(i));
    subplace->set_member_count(static_cast<int64_t>(place.subplaces[i].frames.size()));
    if (full) {
      subplace->mutable_mean()->Add(place.subplaces[i].mean.begin(), place.subplaces[i].mean.end());
    }
  }
  if (full) out.mutable_mean()->Add(place.mean.begin(), place.mean.end());
  std::vector<std::string> robots = place.robot_ids;
  std::sort(robots.begin(), robots.end());
  robots.erase(std::unique(robots.begin(), robots.end()), robots.end());
  for (std::string& robot : robots) out.add_contributing_robots(std::move(robot));
  if (stats.learn_time.has_value()) *out.mutable_create_time() = *stats.learn_time;
  if (full) {
    for (uint64_t frame_id : place.frame_ids) out.add_members()->set_sequence_number(frame_id);
  }
  return out;
}

}  // namespace topos::server
