// topos-client view MAP --out map.html: the map as one self-contained page
// (client/cli/map_page.h).
//
// What the page shows comes from the server: GetMap, ListPlaces in full
// view (counts, subplaces, robots), and an ExportMap stream for the rest —
// the server's place tree (RECORD_KIND_TREE node records: the SLINK
// pointer and height of each place, memory_state.proto) and the map's
// decision log (RECORD_KIND_EVENT records: the PlaceLearned /
// PlaceRecognized events the server stores with each decision).
// `--events FILE` takes the decisions from a `stream --events-out` file
// instead (one session's timeline). Each card shows the thumbnail the
// server keeps of the place (Place.thumbnail_jpeg, full view): one of its
// frames, at most 96 px. Places the server has none for (learned from
// descriptors or raw pixels, or stored before thumbnails existed) get one
// made here, the same way (core/place_thumbnail.h), when `--frames
// ROBOT=FOLDER` names the folder the learning robot streamed (`stream
// --images FOLDER`: its frame i is the folder's i-th image); otherwise the
// card says "no thumbnail".
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "client/cli/commands.h"
#include "client/cli/map_page.h"
#include "client/frame_source.h"
#include "core/place_thumbnail.h"
#include "google/protobuf/util/json_util.h"
#include "google/protobuf/util/time_util.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/memory_state.pb.h"

namespace topos::client::cli {
namespace {

using google::protobuf::util::TimeUtil;

uint64_t PlaceNumber(const std::string& name) {
  uint64_t id = 0;
  const size_t slash = name.rfind('/');
  if (slash != std::string::npos) (void)absl::SimpleAtoi(name.substr(slash + 1), &id);
  return id;
}

std::string Time(const google::protobuf::Timestamp& t) {
  return t.seconds() == 0 && t.nanos() == 0 ? "" : TimeUtil::ToString(t);
}

void AddDecision(const v1::NavigateEvent& e, std::vector<PageDecision>* decisions) {
  if (!e.has_place_learned() && !e.has_place_recognized()) return;
  PageDecision d;
  d.robot = e.robot_id();
  d.time = Time(e.event_time());
  d.learned = e.has_place_learned();
  d.place = PlaceNumber(d.learned ? e.place_learned().place() : e.place_recognized().place());
  d.score = d.learned ? e.place_learned().score() : e.place_recognized().score();
  decisions->push_back(std::move(d));
}

// What the page takes from the map's export: the stored decision log and
// the server's own place tree.
struct ExportedMap {
  std::vector<PageDecision> decisions;
  // Place id -> (the place whose cluster it joins, height): SLINK's pointer
  // representation over the places in learning order (memory_state.proto,
  // TreeNodeRecord). The last learned place, the root's, has no entry.
  std::map<uint64_t, std::pair<uint64_t, double>> merges;
};

absl::StatusOr<ExportedMap> ReadExport(NavigationClient& client, const std::string& map_id) {
  std::string data;
  absl::Status s = client.ExportMap(map_id, [&](const v1::MapArchiveChunk& chunk) {
    if (chunk.has_data()) data += chunk.data();
    return absl::OkStatus();
  });
  if (!s.ok()) return s;
  v1::MapArchive archive;
  if (!archive.ParseFromString(data)) return absl::DataLossError("the export does not parse");
  ExportedMap exported;
  std::map<uint32_t, uint64_t> place_of_leaf;
  std::vector<v1::TreeNodeRecord> nodes;
  for (const v1::MapRecord& record : archive.records()) {
    if (record.kind() == v1::RECORD_KIND_EVENT) {
      v1::NavigateEvent event;
      if (event.ParseFromString(record.value())) AddDecision(event, &exported.decisions);
    } else if (record.kind() == v1::RECORD_KIND_PLACE) {
      v1::LearnedPlaceRecord place;
      if (!place.ParseFromString(record.value())) {
        return absl::DataLossError("a place record of the export does not parse");
      }
      place_of_leaf[place.leaf_index()] = place.place_id();
    } else if (record.kind() == v1::RECORD_KIND_TREE && absl::StartsWith(record.key(), "node/")) {
      v1::TreeNodeRecord node;
      if (!node.ParseFromString(record.value())) {
        return absl::DataLossError("a tree record of the export does not parse");
      }
      nodes.push_back(std::move(node));
    }
  }
  for (const v1::TreeNodeRecord& node : nodes) {
    auto from = place_of_leaf.find(node.key());
    auto to = place_of_leaf.find(node.pointer());
    if (from == place_of_leaf.end() || to == place_of_leaf.end()) {
      return absl::DataLossError(absl::StrCat("tree node ", node.key(), " joins leaf ",
                                              node.pointer(), ", which is no place of the map"));
    }
    exported.merges[from->second] = {to->second, node.height()};
  }
  return exported;
}

absl::Status DecisionsFromFile(const std::string& path, std::vector<PageDecision>* decisions) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  for (std::string line; std::getline(in, line);) {
    v1::NavigateEvent event;
    if (line.empty() || !google::protobuf::util::JsonStringToMessage(line, &event).ok()) continue;
    AddDecision(event, decisions);
  }
  return absl::OkStatus();
}

// A thumbnail of `place` from the frames its learning robot streamed
// (`folders`: robot -> the folder's images in stream order): the middle of
// the members' first run of rising sequence numbers (the frames it was
// learned from; later members are recognitions). Empty when there is none.
std::string ThumbnailFromFrames(
    const v1::Place& place, const std::string& learned_by,
    const std::map<std::string, std::vector<std::filesystem::path>>& folders) {
  auto folder = folders.find(learned_by);
  if (folder == folders.end() || place.members().empty()) return "";
  int run = 1;
  while (run < place.members_size() &&
         place.members(run).sequence_number() > place.members(run - 1).sequence_number()) {
    ++run;
  }
  const uint64_t sequence = place.members(run / 2).sequence_number();
  if (sequence < 1 || sequence > folder->second.size()) return "";
  std::ifstream file(folder->second[sequence - 1], std::ios::binary);
  std::stringstream bytes;
  bytes << file.rdbuf();
  absl::StatusOr<std::string> jpeg = MakeThumbnailJpeg(bytes.str());
  return jpeg.ok() ? *std::move(jpeg) : "";
}

int RunView(const GlobalOptions& global, const std::string& map_arg, const std::string& out,
            const std::string& events, const std::vector<std::string>& frames) {
  std::map<std::string, std::vector<std::filesystem::path>> folders;
  for (const std::string& f : frames) {
    const size_t eq = f.find('=');
    if (eq == 0 || eq == std::string::npos || eq + 1 == f.size()) {
      return UsageError(absl::StrCat("--frames ", f, ": expected ROBOT=FOLDER"));
    }
    absl::StatusOr<std::vector<std::filesystem::path>> images = ListImageFolder(f.substr(eq + 1));
    if (!images.ok()) {
      std::cerr << "topos-client: --frames: " << images.status().message() << std::endl;
      return kExitSourceUnreadable;
    }
    folders[f.substr(0, eq)] = *std::move(images);
  }
  const std::string map_id = MapIdArg(map_arg);
  absl::StatusOr<std::unique_ptr<NavigationClient>> client = MakeClient(global);
  if (!client.ok()) return UsageError(std::string(client.status().message()));
  absl::StatusOr<v1::Map> map = (*client)->GetMap(map_id);
  if (!map.ok()) return Fail(absl::StrCat("map ", map_id), map.status());
  absl::StatusOr<std::vector<v1::Place>> places =
      (*client)->ListPlaces(map_id, v1::PLACE_VIEW_FULL);
  if (!places.ok()) return Fail(absl::StrCat("places of map ", map_id), places.status());
  PageMap page;
  page.name = map->name();
  page.display_name = map->display_name();
  page.created = Time(map->create_time());
  page.frame_count = map->frame_count();
  absl::StatusOr<ExportedMap> exported = ReadExport(**client, map_id);
  if (!exported.ok()) return Fail(absl::StrCat("export of map ", map_id), exported.status());
  page.decisions = std::move(exported->decisions);
  if (!events.empty()) {
    page.decisions.clear();
    if (absl::Status s = DecisionsFromFile(events, &page.decisions); !s.ok()) {
      std::cerr << "topos-client: --events: " << s.message() << std::endl;
      return kExitSourceUnreadable;
    }
  }
  std::stable_sort(page.decisions.begin(), page.decisions.end(),
                   [](const PageDecision& a, const PageDecision& b) { return a.time < b.time; });
  std::map<uint64_t, std::string> learned_by;
  std::map<uint64_t, std::set<std::string>> recognised_by;
  for (const PageDecision& d : page.decisions) {
    if (d.learned) learned_by[d.place] = d.robot;
    if (!d.learned) recognised_by[d.place].insert(d.robot);
  }
  for (const v1::Place& place : *places) {
    PagePlace p;
    p.id = PlaceNumber(place.name());
    p.frames = place.member_count();
    for (const v1::PlaceSubplace& s : place.subplaces())
      p.subplace_frames.push_back(s.member_count());
    p.robots.assign(place.contributing_robots().begin(), place.contributing_robots().end());
    p.learned_by = learned_by[p.id];
    p.recognised_by.assign(recognised_by[p.id].begin(), recognised_by[p.id].end());
    p.recognitions = place.recognition_count();
    p.learned_at = Time(place.create_time());
    p.thumbnail_jpeg = place.thumbnail_jpeg();
    if (p.thumbnail_jpeg.empty())
      p.thumbnail_jpeg = ThumbnailFromFrames(place, p.learned_by, folders);
    if (auto merge = exported->merges.find(p.id); merge != exported->merges.end()) {
      p.merges_into = merge->second.first;
      p.height = merge->second.second;
    }
    page.places.push_back(std::move(p));
  }
  std::ofstream file(out, std::ios::trunc);
  file << RenderMapPage(page);
  file.close();
  if (!file) {
    std::cerr << "topos-client: cannot write " << out << std::endl;
    return kExitSourceUnreadable;
  }
  if (!global.json) {
    std::cout << "wrote " << out << ": " << page.places.size() << " places, "
              << page.decisions.size() << " decisions of maps/" << map_id << '\n';
  }
  return kExitOk;
}

}  // namespace

void AddViewCommand(CLI::App& app, const GlobalOptions& global, int* exit_code) {
  auto flags = std::make_shared<
      std::tuple<std::string, std::string, std::string, std::vector<std::string>>>();
  CLI::App* v = app.add_subcommand("view", "Write a map as one self-contained HTML page");
  v->fallthrough();
  v->footer(
      "The page: the place tree, a card per place (thumbnail, frames, subplaces, robots),\n"
      "and a timeline of the robots' decisions. Open it in any browser; it needs no network.");
  v->add_option("map", std::get<0>(*flags), "Map id")->required();
  v->add_option("--out", std::get<1>(*flags), "The HTML file to write")->required();
  v->add_option("--events", std::get<2>(*flags),
                "Timeline from a `stream --events-out` file instead of the map's decision log");
  v->add_option("--frames", std::get<3>(*flags),
                "ROBOT=FOLDER (repeatable): thumbnails from the folder ROBOT streamed, for places "
                "the server has none of (learned from descriptors)");
  v->callback([&global, flags, exit_code] {
    *exit_code = RunView(global, std::get<0>(*flags), std::get<1>(*flags), std::get<2>(*flags),
                         std::get<3>(*flags));
  });
}

}  // namespace topos::client::cli
