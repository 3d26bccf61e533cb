// topos-server: the Topos place-recognition server.
//
// Flags and the --config file: see server/server_options.h. SIGTERM/SIGINT
// drain the server (health NOT_SERVING, in-flight streams get
// --drain-grace-ms) and close the database cleanly. SIGHUP reloads the TLS
// files and the credentials file (open streams stay, unless their caller
// lost access).
//
// `topos-server --check-data-dir DIR` serves nothing: it checks a stopped
// server's data directory (server/data_dir_check.h), prints one line per
// map, and exits 0 when everything agrees, 1 when something does not, 2
// when the directory cannot be opened.
#include <pthread.h>
#include <signal.h>

#include <iostream>
#include <string>
#include <vector>

#include "base/allocator_tuning.h"
#include "server/data_dir_check.h"
#include "server/server_options.h"
#include "server/topos_server.h"

namespace {

int CheckDataDirMain(const std::string& path) {
  absl::StatusOr<topos::server::DataDirReport> report = topos::server::CheckDataDir(path);
  if (!report.ok()) {
    std::cerr << "topos-server: cannot check " << path << ": " << report.status() << "\n";
    return 2;
  }
  for (const std::string& line : report->map_lines) std::cout << line << "\n";
  for (const std::string& problem : report->problems) std::cout << "PROBLEM: " << problem << "\n";
  std::cout << path << ": " << report->maps << " maps, " << report->places << " places, "
            << report->events << " events, " << report->sessions << " sessions: "
            << (report->problems.empty() ? "consistent" : "INCONSISTENT") << std::endl;
  return report->problems.empty() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  using topos::server::ServerOptions;
  if (argc == 3 && std::string(argv[1]) == "--check-data-dir") return CheckDataDirMain(argv[2]);
  topos::TuneAllocatorForFrames();
  // Block the stop signals before any thread starts, so every thread
  // inherits the mask and main alone receives them in sigwait.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  std::vector<std::string> args(argv + 1, argv + argc);
  absl::StatusOr<topos::server::ParsedFlags> flags = topos::server::ParseServerFlags(args);
  if (!flags.ok()) {
    const bool help = flags.status().code() == absl::StatusCode::kNotFound;
    (help ? std::cout : std::cerr)
        << (help ? "" : "topos-server: ") << flags.status().message() << (help ? "" : "\n")
        << (help ? "" : topos::server::ServerUsage());
    return help ? 0 : 2;
  }
  topos::v1::ServerConfig config;
  if (!flags->config_file.empty()) {
    absl::StatusOr<topos::v1::ServerConfig> file =
        topos::server::LoadServerConfig(flags->config_file);
    if (!file.ok()) {
      std::cerr << "topos-server: " << file.status().message() << "\n";
      return 2;
    }
    config = *std::move(file);
  }
  config.MergeFrom(flags->config);
  absl::StatusOr<ServerOptions> options = topos::server::ToServerOptions(config);
  if (!options.ok()) {
    std::cerr << "topos-server: " << options.status().message() << "\n";
    return 2;
  }

  absl::StatusOr<std::unique_ptr<topos::server::ToposServer>> server =
      topos::server::ToposServer::Start(*options);
  if (!server.ok()) {
    std::cerr << "topos-server: cannot start: " << server.status() << "\n";
    return 1;
  }
  std::cout << "topos-server listening on port " << (*server)->port() << ", data in "
            << options->data_dir;
  if ((*server)->metrics_port() != 0)
    std::cout << ", metrics on port " << (*server)->metrics_port();
  std::cout << std::endl;

  int signal_number = 0;
  while (sigwait(&stop_signals, &signal_number) == 0 && signal_number == SIGHUP) {
    const absl::Status reloaded = (*server)->Reload();
    if (reloaded.ok()) {
      std::cout << "topos-server: SIGHUP, TLS and credentials reloaded" << std::endl;
    } else {
      std::cerr << "topos-server: SIGHUP, reload refused, the previous files stay in force: "
                << reloaded.message() << std::endl;
    }
  }
  std::cout << "topos-server: signal " << signal_number << ", draining" << std::endl;
  (*server)->Shutdown();
  std::cout << "topos-server: stopped cleanly" << std::endl;
  return 0;
}
