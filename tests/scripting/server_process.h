// ServerProcess: a real `topos-server` binary run as a child process, for
// tests that must kill it (SIGKILL) or talk to it from another language.
//
// Start() forks/execs the binary with `--listen 127.0.0.1:0 --data-dir DIR`
// plus any extra flags and waits for its "listening on port N" line (which
// also names the metrics port when there is one). The
// destructor SIGKILLs and reaps the child if it is still running, so a failing
// test never leaves a server behind.
//
// Not thread-safe; one test thread owns it.
#ifndef TOPOS_TESTS_SCRIPTING_SERVER_PROCESS_H_
#define TOPOS_TESTS_SCRIPTING_SERVER_PROCESS_H_

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace topos::testing {

// TOPOS_BINARY_DIR "/bin/topos-server".
std::string ServerBinaryPath();

class ServerProcess {
 public:
  // NOT_FOUND when `binary` is not executable; UNAVAILABLE when the server
  // exits or prints nothing usable within `startup_timeout_ms`.
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(
      const std::string& binary, const std::string& data_dir,
      const std::vector<std::string>& extra_flags = {}, int startup_timeout_ms = 20000);

  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }
  // The Prometheus endpoint's port (started with --metrics-listen), else 0.
  int metrics_port() const { return metrics_port_; }
  pid_t pid() const { return pid_; }
  std::string target() const { return "127.0.0.1:" + std::to_string(port_); }

  // Sends `signal` and waits for the child to exit; returns its wait status
  // (as from waitpid), or -1 when it was already reaped.
  int KillAndWait(int signal);

  // Sends `signal` without waiting (e.g. SIGTERM, then WaitForExit).
  void Signal(int signal);
  // Waits up to `timeout_ms` for the child to exit; its wait status, or -1
  // when it is still running (or was already reaped).
  int WaitForExit(int timeout_ms);

 private:
  ServerProcess(pid_t pid, int stdout_fd, int port, int metrics_port)
      : pid_(pid), stdout_fd_(stdout_fd), port_(port), metrics_port_(metrics_port) {}

  pid_t pid_;
  int stdout_fd_;
  int port_;
  int metrics_port_;
};

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SCRIPTING_SERVER_PROCESS_H_
