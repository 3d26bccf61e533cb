// topos-client: the command line of Topos — stream a robot's camera into a
// map, and list, inspect, watch, export, import and delete maps by hand.
// `topos-client --help` and `topos-client COMMAND --help` say how; the
// README has examples. Exit codes: client/cli/cli_common.h.
#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "client/cli/cli_common.h"
#include "client/cli/commands.h"

int main(int argc, char** argv) {
  using namespace topos::client::cli;
  GlobalOptions global;
  int exit_code = kExitOk;
  CLI::App app{"topos-client: stream a robot's camera into a Topos map, and manage maps."};
  app.name("topos-client");
  app.require_subcommand(1);
  app.footer(kExitCodeHelp);
  app.add_option("--server", global.servers,
                 "Server address(es) HOST:PORT, comma-separated: the next ones are failed over to")
      ->delimiter(',')
      ->envname("TOPOS_SERVER")
      ->capture_default_str();
  app.add_option("--timeout", global.timeout_seconds, "Deadline of each call, seconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--connect-timeout", global.connect_timeout_seconds,
                 "How long to try each address, seconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--tls-ca", global.security.tls_ca,
                 "PEM CA that signed the server's certificate: talk TLS (default: plaintext)")
      ->envname("TOPOS_TLS_CA")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-cert", global.security.tls_cert,
                 "PEM client certificate, for servers that ask for one (mutual TLS)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", global.security.tls_key, "PEM key of --tls-cert")
      ->check(CLI::ExistingFile);
  app.add_option("--token-file", global.security.token_file,
                 "File whose first line is the bearer token (else $TOPOS_TOKEN)")
      ->check(CLI::ExistingFile);
  app.add_flag("--json", global.json, "One JSON object per line (protobuf JSON mapping)");
  app.add_flag("-v,--verbose", global.verbose, "Also print every frame's result");
  app.add_flag("-q,--quiet", global.quiet, "No progress bar and no summary");

  AddStreamCommand(app, global, &exit_code);
  AddMapCommands(app, global, &exit_code);
  AddLiveCommands(app, global, &exit_code);
  AddTransferCommands(app, global, &exit_code);
  AddMoveCommand(app, global, &exit_code);
  AddViewCommand(app, global, &exit_code);

  // CLI11 answers a misspelt command with "A subcommand is required": name
  // it instead (the first word that is neither a flag nor a flag's value).
  std::vector<std::string> commands;
  for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    commands.push_back(sub->get_name());
  }
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--") break;
    if (arg[0] == '-') {
      if (arg == "--server" || arg == "--timeout" || arg == "--connect-timeout" ||
          arg == "--tls-ca" || arg == "--tls-cert" || arg == "--tls-key" || arg == "--token-file") {
        ++i;
      }
      continue;
    }
    if (std::find(commands.begin(), commands.end(), arg) == commands.end()) {
      return UsageError(absl::StrCat("unknown command '", arg,
                                     "' (commands: ", absl::StrJoin(commands, ", "), ")"));
    }
    break;
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);  // --help
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints the message and the --help hint
    return kExitUsage;
  }
  return exit_code;
}
