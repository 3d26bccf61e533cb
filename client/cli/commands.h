// The subcommands of topos-client. Each Add* function registers its
// subcommands (flags, help, and a callback that runs the command) on `app`;
// the callback stores the command's exit code in `*exit_code`.
//
// Thread-safety: called once from main, before parsing.
#ifndef TOPOS_CLIENT_CLI_COMMANDS_H_
#define TOPOS_CLIENT_CLI_COMMANDS_H_

#include "CLI/CLI.hpp"
#include "client/cli/cli_common.h"

namespace topos::client::cli {

// stream (client/cli/stream_command.cc).
void AddStreamCommand(CLI::App& app, const GlobalOptions& global, int* exit_code);
// maps list|create|show|delete|set-state, places list|show (client/cli/map_commands.cc).
void AddMapCommands(CLI::App& app, const GlobalOptions& global, int* exit_code);
// watch, recognize, health (client/cli/live_commands.cc).
void AddLiveCommands(CLI::App& app, const GlobalOptions& global, int* exit_code);
// export, import (client/cli/transfer_commands.cc).
void AddTransferCommands(CLI::App& app, const GlobalOptions& global, int* exit_code);
// move-map (client/cli/move_command.cc).
void AddMoveCommand(CLI::App& app, const GlobalOptions& global, int* exit_code);
// view (client/cli/view_command.cc).
void AddViewCommand(CLI::App& app, const GlobalOptions& global, int* exit_code);

}  // namespace topos::client::cli

#endif  // TOPOS_CLIENT_CLI_COMMANDS_H_
