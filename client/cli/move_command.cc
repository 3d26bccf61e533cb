// topos-client move-map: moves a map from one server to another
// (client/map_move.h; docs/scaling.md, "Moving a map").
#include <iostream>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli/commands.h"
#include "client/map_move.h"

namespace topos::client::cli {
namespace {

struct MoveFlags {
  std::string map;
  std::string from;
  std::string to;
  bool delete_source = false;
  double detach_wait_seconds = 10;
};

int RunMove(const GlobalOptions& global, const MoveFlags& flags) {
  if (flags.from == flags.to) return UsageError("--from and --to name the same server");
  MoveOptions options;
  options.client.rpc_timeout =
      std::chrono::milliseconds(static_cast<int64_t>(global.timeout_seconds * 1000));
  options.client.connect_timeout =
      std::chrono::milliseconds(static_cast<int64_t>(global.connect_timeout_seconds * 1000));
  options.source_after =
      flags.delete_source ? SourceAfterMove::kDelete : SourceAfterMove::kReadOnly;
  options.detach_wait =
      std::chrono::milliseconds(static_cast<int64_t>(flags.detach_wait_seconds * 1000));
  const std::string map_id = MapIdArg(flags.map);
  absl::StatusOr<MoveResult> moved = MoveMapBetweenServers(map_id, flags.from, flags.to, options);
  if (!moved.ok()) return Fail(absl::StrCat("move-map ", map_id), moved.status());
  if (global.json) {
    std::cout << absl::StrFormat(
        "{\"map\":\"%s\",\"from\":\"%s\",\"to\":\"%s\",\"placeCount\":\"%d\",\"sourceDeleted\":%s}\n",
        moved->moved.name(), flags.from, flags.to, moved->moved.place_count(),
        moved->source_deleted ? "true" : "false");
    return kExitOk;
  }
  std::cout << absl::StrFormat("moved %s (%d places) from %s to %s\n", moved->moved.name(),
                               moved->moved.place_count(), flags.from, flags.to);
  if (moved->source_deleted) {
    std::cout << "deleted it on " << flags.from << '\n';
  } else {
    std::cout << "left it read-only on " << flags.from
              << (flags.delete_source ? " (robots' streams were still attached)" : "")
              << "; once the proxy routes " << moved->moved.name() << " to " << flags.to
              << ", delete it with: topos-client --server " << flags.from << " maps delete "
              << map_id << '\n';
  }
  return kExitOk;
}

}  // namespace

void AddMoveCommand(CLI::App& app, const GlobalOptions& global, int* exit_code) {
  auto flags = std::make_shared<MoveFlags>();
  CLI::App* m = app.add_subcommand(
      "move-map",
      "Move a map to another server: writes refused on the old one during the move (robots "
      "streaming into it get FAILED_PRECONDITION), ExportMap relayed into ImportMap, checked; "
      "the old copy is then left read-only, or deleted with --delete-source");
  m->fallthrough();
  m->add_option("map", flags->map, "Map id")->required();
  m->add_option("--from", flags->from, "The server holding the map now (host:port)")->required();
  m->add_option("--to", flags->to, "The server to move it to (host:port)")->required();
  m->add_flag("--delete-source", flags->delete_source,
              "Delete the old copy after the move (for clients that name servers directly; "
              "behind a proxy leave it read-only, point the proxy at --to, then delete it)");
  m->add_option("--detach-wait", flags->detach_wait_seconds,
                "With --delete-source: seconds to wait for robots' streams on the old copy to "
                "end before leaving it read-only")
      ->check(CLI::NonNegativeNumber);
  m->callback([&global, flags, exit_code] { *exit_code = RunMove(global, *flags); });
}

}  // namespace topos::client::cli
