// topos-client maps list|create|show|delete|set-state and places list|show.
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/commands.h"
#include "client/cli/event_log.h"
#include "google/protobuf/util/json_util.h"
#include "google/protobuf/util/time_util.h"

namespace topos::client::cli {
namespace {

using google::protobuf::util::TimeUtil;

std::string Time(const google::protobuf::Timestamp& t) {
  if (t.seconds() == 0 && t.nanos() == 0) return "-";
  std::string text = TimeUtil::ToString(t);
  return text.substr(0, 19) + "Z";  // to the second
}

std::string PrettyJson(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  if (!google::protobuf::util::MessageToJsonString(message, &json, options).ok()) return "{}";
  return json;
}

// "active", "moving", "read-only": MapState as the command line names it.
std::string StateArg(v1::MapState state) {
  switch (state) {
    case v1::MAP_STATE_MOVING:
      return "moving";
    case v1::MAP_STATE_READ_ONLY:
      return "read-only";
    default:
      return "active";
  }
}

template <typename Body>
int WithClient(const GlobalOptions& global, Body body) {
  absl::StatusOr<std::unique_ptr<NavigationClient>> client = MakeClient(global);
  if (!client.ok()) return UsageError(std::string(client.status().message()));
  return body(**client);
}

int MapsList(const GlobalOptions& global) {
  return WithClient(global, [&](NavigationClient& client) {
    absl::StatusOr<std::vector<v1::Map>> maps = client.ListMaps();
    if (!maps.ok()) return Fail("maps list", maps.status());
    if (global.json) {
      for (const v1::Map& map : *maps) std::cout << ToJsonLine(map) << '\n';
      return static_cast<int>(kExitOk);
    }
    if (maps->empty()) {
      std::cout << "no maps (create one with: topos-client maps create ID)\n";
      return static_cast<int>(kExitOk);
    }
    std::cout << absl::StrFormat("%-32s %7s %8s  %-20s  %s\n", "MAP", "PLACES", "FRAMES", "CREATED",
                                 "DISPLAY NAME");
    for (const v1::Map& map : *maps) {
      std::cout << absl::StrFormat("%-32s %7d %8d  %-20s  %s\n", map.name(), map.place_count(),
                                   map.frame_count(), Time(map.create_time()), map.display_name());
    }
    return static_cast<int>(kExitOk);
  });
}

int MapsCreate(const GlobalOptions& global, const std::string& id, const std::string& display_name,
               const std::string& config) {
  v1::Map map;
  map.set_display_name(display_name);
  if (!config.empty()) {
    // A file holding MapConfig JSON, or the JSON itself.
    std::string text = config;
    if (config.front() != '{') {
      std::ifstream in(config);
      std::stringstream buffer;
      buffer << in.rdbuf();
      if (!in) {
        std::cerr << "topos-client: --config: cannot read " << config << std::endl;
        return static_cast<int>(kExitSourceUnreadable);
      }
      text = buffer.str();
    }
    const auto parsed = google::protobuf::util::JsonStringToMessage(text, map.mutable_config());
    if (!parsed.ok()) {
      return UsageError(absl::StrCat("--config is not a topos.v1.MapConfig in JSON: ",
                                     std::string(parsed.message())));
    }
  }
  return WithClient(global, [&](NavigationClient& client) {
    absl::StatusOr<v1::Map> created = client.CreateMap(MapIdArg(id), map);
    if (!created.ok()) return Fail(absl::StrCat("maps create ", id), created.status());
    if (global.json) {
      std::cout << ToJsonLine(*created) << '\n';
    } else {
      std::cout << absl::StrFormat("created %s (descriptor fingerprint %016x)\n", created->name(),
                                   created->descriptor_fingerprint());
    }
    return static_cast<int>(kExitOk);
  });
}

int MapsShow(const GlobalOptions& global, const std::string& id) {
  return WithClient(global, [&](NavigationClient& client) {
    absl::StatusOr<v1::Map> map = client.GetMap(MapIdArg(id));
    if (!map.ok()) return Fail(absl::StrCat("map ", id), map.status());
    if (global.json) {
      std::cout << ToJsonLine(*map) << '\n';
      return static_cast<int>(kExitOk);
    }
    std::cout << absl::StrFormat(
        "%s\n  display name: %s\n  created:      %s\n  places:       %d\n  frames:       %d\n"
        "  descriptor fingerprint: %016x\n  config:\n",
        map->name(), map->display_name().empty() ? "-" : map->display_name(),
        Time(map->create_time()), map->place_count(), map->frame_count(),
        map->descriptor_fingerprint());
    if (map->state() != v1::MAP_STATE_UNSPECIFIED && map->state() != v1::MAP_STATE_ACTIVE) {
      std::cout << "  state:        " << StateArg(map->state())
                << (map->state_reason().empty() ? "" : absl::StrCat(" (", map->state_reason(), ")"))
                << '\n';
    }
    std::istringstream config(PrettyJson(map->config()));
    for (std::string line; std::getline(config, line);) std::cout << "    " << line << '\n';
    return static_cast<int>(kExitOk);
  });
}

int MapsSetState(const GlobalOptions& global, const std::string& id, const std::string& state,
                 const std::string& reason) {
  v1::MapState value = v1::MAP_STATE_UNSPECIFIED;
  for (v1::MapState s : {v1::MAP_STATE_ACTIVE, v1::MAP_STATE_MOVING, v1::MAP_STATE_READ_ONLY}) {
    if (state == StateArg(s)) value = s;
  }
  if (value == v1::MAP_STATE_UNSPECIFIED) {
    return UsageError("the state must be active, moving or read-only");
  }
  return WithClient(global, [&](NavigationClient& client) {
    absl::StatusOr<v1::Map> map = client.SetMapState(MapIdArg(id), value, reason);
    if (!map.ok()) return Fail(absl::StrCat("maps set-state ", id), map.status());
    if (global.json) {
      std::cout << ToJsonLine(*map) << '\n';
    } else {
      std::cout << map->name() << " is " << state << '\n';
    }
    return static_cast<int>(kExitOk);
  });
}

int MapsDelete(const GlobalOptions& global, const std::string& id) {
  return WithClient(global, [&](NavigationClient& client) {
    absl::Status s = client.DeleteMap(MapIdArg(id));
    if (!s.ok()) return Fail(absl::StrCat("maps delete ", id), s);
    if (!global.json) std::cout << "deleted maps/" << MapIdArg(id) << '\n';
    return static_cast<int>(kExitOk);
  });
}

void PrintPlace(const v1::Place& place, bool details) {
  std::vector<std::string> subplaces;
  for (const v1::PlaceSubplace& s : place.subplaces()) {
    subplaces.push_back(absl::StrCat(s.member_count()));
  }
  std::cout << absl::StrFormat(
      "%-10s %6d frames  subplaces [%s]  recognised %dx  robots %s  learned %s\n",
      ShortPlaceName(place.name()), place.member_count(), absl::StrJoin(subplaces, " "),
      place.recognition_count(),
      place.contributing_robots().empty() ? "-" : absl::StrJoin(place.contributing_robots(), ","),
      Time(place.create_time()));
  if (!details) return;
  std::cout << "  name: " << place.name() << '\n';
  if (!place.members().empty()) {
    std::vector<uint64_t> sequence;
    for (const v1::PlaceMember& m : place.members()) sequence.push_back(m.sequence_number());
    std::cout << "  members (sequence numbers): " << absl::StrJoin(sequence, " ") << '\n';
  }
  if (!place.mean().empty()) std::cout << "  mean descriptor: " << place.mean_size() << " values\n";
  if (!place.thumbnail_jpeg().empty()) {
    std::cout << "  thumbnail: " << place.thumbnail_jpeg().size() << " bytes of JPEG\n";
  }
}

int PlacesList(const GlobalOptions& global, const std::string& map_id, bool full) {
  return WithClient(global, [&](NavigationClient& client) {
    absl::StatusOr<std::vector<v1::Place>> places =
        client.ListPlaces(MapIdArg(map_id), full ? v1::PLACE_VIEW_FULL : v1::PLACE_VIEW_BASIC);
    if (!places.ok()) return Fail(absl::StrCat("places of map ", map_id), places.status());
    for (const v1::Place& place : *places) {
      if (global.json) {
        std::cout << ToJsonLine(place) << '\n';
      } else {
        PrintPlace(place, false);
      }
    }
    if (!global.json && places->empty())
      std::cout << "maps/" << MapIdArg(map_id) << " has no places yet\n";
    return static_cast<int>(kExitOk);
  });
}

int PlacesShow(const GlobalOptions& global, const std::string& map_id, const std::string& place_id,
               bool basic) {
  return WithClient(global, [&](NavigationClient& client) {
    absl::StatusOr<v1::Place> place = client.GetPlace(
        MapIdArg(map_id), PlaceIdArg(place_id), basic ? v1::PLACE_VIEW_BASIC : v1::PLACE_VIEW_FULL);
    if (!place.ok()) return Fail(absl::StrCat("place ", place_id), place.status());
    if (global.json) {
      std::cout << ToJsonLine(*place) << '\n';
    } else {
      PrintPlace(*place, true);
    }
    return static_cast<int>(kExitOk);
  });
}

}  // namespace

void AddMapCommands(CLI::App& app, const GlobalOptions& global, int* exit_code) {
  CLI::App* maps = app.add_subcommand("maps", "List, create, show and delete maps");
  maps->require_subcommand(1);
  maps->fallthrough();

  maps->add_subcommand("list", "List every map with its place and frame counts")
      ->fallthrough()
      ->callback([&global, exit_code] { *exit_code = MapsList(global); });

  auto create = std::make_shared<std::tuple<std::string, std::string, std::string>>();
  CLI::App* c = maps->add_subcommand("create", "Create a map");
  c->fallthrough();
  c->add_option("map", std::get<0>(*create), "New map id, [a-z][a-z0-9-]{0,62}")->required();
  c->add_option("--display-name", std::get<1>(*create), "Free text for people");
  c->add_option("--config", std::get<2>(*create),
                "MapConfig as JSON, or a file holding it (unset fields take the map defaults)");
  c->callback([&global, create, exit_code] {
    *exit_code =
        MapsCreate(global, std::get<0>(*create), std::get<1>(*create), std::get<2>(*create));
  });

  auto show = std::make_shared<std::string>();
  CLI::App* s = maps->add_subcommand("show", "Show a map with its resolved configuration");
  s->fallthrough();
  s->add_option("map", *show, "Map id")->required();
  s->callback([&global, show, exit_code] { *exit_code = MapsShow(global, *show); });

  auto del = std::make_shared<std::string>();
  CLI::App* d = maps->add_subcommand("delete", "Delete a map and everything in it");
  d->fallthrough();
  d->add_option("map", *del, "Map id")->required();
  d->callback([&global, del, exit_code] { *exit_code = MapsDelete(global, *del); });

  auto state = std::make_shared<std::tuple<std::string, std::string, std::string>>();
  CLI::App* st = maps->add_subcommand(
      "set-state",
      "Make a map active, moving or read-only on the server (moving and read-only refuse "
      "writes; move-map sets them itself, this is for ending a move that died)");
  st->fallthrough();
  st->add_option("map", std::get<0>(*state), "Map id")->required();
  st->add_option("state", std::get<1>(*state), "active, moving or read-only")
      ->required()
      ->check(CLI::IsMember({"active", "moving", "read-only"}));
  st->add_option("--reason", std::get<2>(*state), "Why, shown to the writers it refuses");
  st->callback([&global, state, exit_code] {
    *exit_code = MapsSetState(global, std::get<0>(*state), std::get<1>(*state), std::get<2>(*state));
  });

  CLI::App* places = app.add_subcommand("places", "List and show a map's learned places");
  places->require_subcommand(1);
  places->fallthrough();

  auto list = std::make_shared<std::pair<std::string, bool>>();
  CLI::App* l = places->add_subcommand("list", "List a map's places in id order");
  l->fallthrough();
  l->add_option("map", list->first, "Map id")->required();
  l->add_flag("--full", list->second, "Include means and members (with --json)");
  l->callback(
      [&global, list, exit_code] { *exit_code = PlacesList(global, list->first, list->second); });

  auto one = std::make_shared<std::tuple<std::string, std::string, bool>>();
  CLI::App* p = places->add_subcommand("show", "Show one place with its members");
  p->fallthrough();
  p->add_option("map", std::get<0>(*one), "Map id")->required();
  p->add_option("place", std::get<1>(*one), "Place id (the number in maps/M/places/N)")->required();
  p->add_flag("--basic", std::get<2>(*one), "Counts only, no members or means");
  p->callback([&global, one, exit_code] {
    *exit_code = PlacesShow(global, std::get<0>(*one), std::get<1>(*one), std::get<2>(*one));
  });
}

}  // namespace topos::client::cli
