#include "server/data_dir_check.h"

#include <filesystem>
#include <map>
#include <set>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "server/map_runtime.h"
#include "server/metrics.h"
#include "core/place_thumbnail.h"
#include "storage/map_store.h"
#include "topos/v1/detector_state.pb.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/navigate.pb.h"
#include "topos/v1/session.pb.h"

namespace topos::server {
namespace {

using topos::v1::RECORD_KIND_EVENT;
using topos::v1::RECORD_KIND_PLACE;
using topos::v1::RECORD_KIND_SESSION;
using topos::v1::RECORD_KIND_THUMBNAIL;

constexpr char kFrameInfix[] = "/frame/";

// The checks of one map; appends to `report`. An error status means the
// store itself failed (not an inconsistency of the map).
absl::Status CheckMap(storage::MapStore* store, const std::string& map_id,
                      const topos::v1::Map& map, ServerMetrics* metrics, DataDirReport* report) {
  auto problem = [&](std::string what) {
    report->problems.push_back(absl::StrCat("map ", map_id, ": ", std::move(what)));
  };
  const size_t problems_before = report->problems.size();

  // As the server loads it: records parse, tree, models and places agree.
  absl::StatusOr<std::unique_ptr<MapRuntime>> runtime = MapRuntime::Load(map_id, store, metrics);
  if (!runtime.ok()) problem(absl::StrCat("does not load: ", runtime.status().message()));

  absl::StatusOr<std::vector<storage::StoredRecord>> places =
      store->ListRecords(map_id, RECORD_KIND_PLACE, "", 0);
  if (!places.ok()) return places.status();
  std::set<uint64_t> place_ids;
  for (const storage::StoredRecord& record : *places) {
    uint64_t id = 0;
    if (!absl::SimpleHexAtoi(record.key, &id)) {
      problem(absl::StrCat("place record key '", record.key, "' is not a hex id"));
      continue;
    }
    place_ids.insert(id);
  }
  if (map.place_count() != static_cast<int64_t>(places->size())) {
    problem(absl::StrCat("place_count is ", map.place_count(), " but ", places->size(),
                         " places are stored"));
  }

  absl::StatusOr<std::vector<storage::StoredRecord>> thumbnails =
      store->ListRecords(map_id, RECORD_KIND_THUMBNAIL, "", 0);
  if (!thumbnails.ok()) return thumbnails.status();
  for (const storage::StoredRecord& record : *thumbnails) {
    topos::v1::PlaceThumbnailRecord thumbnail;
    uint64_t id = 0;
    if (!thumbnail.ParseFromString(record.value) || thumbnail.jpeg().empty() ||
        thumbnail.jpeg().size() > static_cast<size_t>(kThumbnailMaxBytes)) {
      problem(absl::StrCat("thumbnail ", record.key, " does not parse as a bounded JPEG"));
    } else if (!absl::SimpleHexAtoi(record.key, &id) || place_ids.count(id) == 0) {
      problem(absl::StrCat("thumbnail ", record.key, " is of no stored place"));
    }
  }

  absl::StatusOr<std::vector<storage::StoredRecord>> events =
      store->ListRecords(map_id, RECORD_KIND_EVENT, "", 0);
  if (!events.ok()) return events.status();
  for (const storage::StoredRecord& record : *events) {
    topos::v1::NavigateEvent event;
    if (!event.ParseFromString(record.value)) {
      problem(absl::StrCat("event ", record.key, " does not parse"));
      continue;
    }
    const std::string& place = event.has_place_learned() ? event.place_learned().place()
                                                         : event.place_recognized().place();
    const std::string prefix = absl::StrCat(map.name(), "/places/");
    uint64_t place_id = 0;
    if (place.rfind(prefix, 0) != 0 || !absl::SimpleAtoi(place.substr(prefix.size()), &place_id)) {
      problem(absl::StrCat("event ", record.key, " names no place of the map: '", place, "'"));
    } else if (place_ids.count(place_id) == 0) {
      problem(absl::StrCat("event ", record.key, " names ", place, ", which is not stored"));
    }
    if (event.map() != map.name()) {
      problem(absl::StrCat("event ", record.key, " is of map '", event.map(), "'"));
    }
  }

  absl::StatusOr<std::vector<storage::StoredRecord>> sessions =
      store->ListRecords(map_id, RECORD_KIND_SESSION, "", 0);
  if (!sessions.ok()) return sessions.status();
  std::set<std::string> session_ids;
  int64_t frames = 0;
  for (const storage::StoredRecord& record : *sessions) {  // key order: a session before its frames
    const size_t infix = record.key.find(kFrameInfix);
    if (infix == std::string::npos) {
      topos::v1::SessionRecord session;
      if (!session.ParseFromString(record.value) || session.session_id() != record.key) {
        problem(absl::StrCat("session ", record.key, " does not parse as its own record"));
      }
      session_ids.insert(record.key);
      continue;
    }
    ++frames;
    topos::v1::DetectorFrame frame;
    if (!frame.ParseFromString(record.value)) {
      problem(absl::StrCat("session frame ", record.key, " does not parse"));
    }
    if (session_ids.count(record.key.substr(0, infix)) == 0) {
      problem(absl::StrCat("session frame ", record.key, " belongs to no stored session"));
    }
  }

  report->places += static_cast<int64_t>(places->size());
  report->events += static_cast<int64_t>(events->size());
  report->sessions += static_cast<int64_t>(session_ids.size());
  report->session_frames += frames;
  report->map_lines.push_back(absl::StrCat(
      "map ", map_id, ": ", places->size(), " places, ", events->size(), " events, ",
      session_ids.size(), " sessions (", frames, " open-place frames), ", map.frame_count(),
      " frames: ", report->problems.size() == problems_before ? "consistent" : "INCONSISTENT"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<DataDirReport> CheckDataDir(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_directory(path, ec)) {
    return absl::NotFoundError(absl::StrCat("no data directory at ", path));
  }
  storage::MapStoreOptions options;
  options.create_if_missing = false;
  absl::StatusOr<std::unique_ptr<storage::MapStore>> store = storage::MapStore::Open(path, options);
  if (!store.ok()) return store.status();
  ServerMetrics metrics("check-data-dir");
  DataDirReport report;
  std::string after;
  while (true) {
    absl::StatusOr<std::vector<std::pair<std::string, topos::v1::Map>>> page =
        (*store)->ListMaps(after, 100);
    if (!page.ok()) return page.status();
    if (page->empty()) break;
    for (const auto& [map_id, map] : *page) {
      ++report.maps;
      if (absl::Status checked = CheckMap(store->get(), map_id, map, &metrics, &report);
          !checked.ok()) {
        return checked;
      }
      after = map_id;
    }
  }
  return report;
}

}  // namespace topos::server
