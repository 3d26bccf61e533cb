// SpawnedServer: a topos-server binary started by a benchmark tool as a
// child process on 127.0.0.1 with an OS-chosen port, so the tool can read
// the server's CPU time and memory from /proc/<pid>.
//
// Start() forks/execs `binary --listen 127.0.0.1:0 --data-dir DIR [extra]`
// and waits for its "listening on port N" line. The destructor sends
// SIGTERM, waits up to 10 s, then SIGKILLs and reaps: a tool that exits
// early never leaves a server behind.
//
// Not thread-safe; one thread owns it.
#ifndef TOPOS_BENCH_LIB_SPAWNED_SERVER_H_
#define TOPOS_BENCH_LIB_SPAWNED_SERVER_H_

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace topos::bench {

class SpawnedServer {
 public:
  // NOT_FOUND when `binary` is not executable; UNAVAILABLE when the server
  // exits or announces no port within `startup_timeout_ms`.
  static absl::StatusOr<std::unique_ptr<SpawnedServer>> Start(
      const std::string& binary, const std::string& data_dir,
      const std::vector<std::string>& extra_flags, int startup_timeout_ms = 30000);

  ~SpawnedServer();
  SpawnedServer(const SpawnedServer&) = delete;
  SpawnedServer& operator=(const SpawnedServer&) = delete;

  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  std::string target() const { return "127.0.0.1:" + std::to_string(port_); }

  // Sends `signal` and reaps the child; its wait status (as from waitpid),
  // or -1 when it was already reaped. The destructor then does nothing.
  int KillAndWait(int signal);

 private:
  SpawnedServer(pid_t pid, int stdout_fd, int port)
      : pid_(pid), stdout_fd_(stdout_fd), port_(port) {}

  pid_t pid_;
  int stdout_fd_;
  int port_;
};

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_SPAWNED_SERVER_H_
