#include "tests/scripting/server_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace topos::testing {

std::string ServerBinaryPath() { return std::string(TOPOS_BINARY_DIR) + "/bin/topos-server"; }

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(
    const std::string& binary, const std::string& data_dir,
    const std::vector<std::string>& extra_flags, int startup_timeout_ms) {
  if (access(binary.c_str(), X_OK) != 0) {
    return absl::NotFoundError(absl::StrCat("server binary ", binary, " is not executable"));
  }
  std::vector<std::string> args = {binary, "--listen", "127.0.0.1:0", "--data-dir", data_dir};
  args.insert(args.end(), extra_flags.begin(), extra_flags.end());
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  argv.push_back(nullptr);

  int out[2];
  if (pipe2(out, O_CLOEXEC) != 0) return absl::InternalError("pipe2 failed");
  const pid_t pid = fork();
  if (pid < 0) {
    close(out[0]);
    close(out[1]);
    return absl::InternalError("fork failed");
  }
  if (pid == 0) {
    // Child: stdout into the pipe, stderr stays the test's (visible in logs).
    dup2(out[1], STDOUT_FILENO);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(out[1]);

  // Read until the "listening on port N" line; the server prints nothing
  // else on stdout before it.
  std::string output;
  const auto give_up =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(startup_timeout_ms);
  const std::string marker = "listening on port ";
  for (;;) {
    const size_t at = output.find(marker);
    const size_t line_end = at == std::string::npos ? at : output.find('\n', at);
    if (line_end != std::string::npos) {
      const int port = std::atoi(output.c_str() + at + marker.size());
      if (port <= 0) break;
      const std::string metrics_marker = "metrics on port ";
      const size_t metrics_at = output.find(metrics_marker, at);
      const int metrics_port = metrics_at < line_end
                                   ? std::atoi(output.c_str() + metrics_at + metrics_marker.size())
                                   : 0;
      return std::unique_ptr<ServerProcess>(new ServerProcess(pid, out[0], port, metrics_port));
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        give_up - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd fd{out[0], POLLIN, 0};
    if (poll(&fd, 1, static_cast<int>(left.count())) <= 0) break;
    char buffer[512];
    const ssize_t n = read(out[0], buffer, sizeof(buffer));
    if (n <= 0) break;  // the server exited
    output.append(buffer, static_cast<size_t>(n));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  close(out[0]);
  return absl::UnavailableError(
      absl::StrCat("topos-server did not report its port; stdout was: '", output, "'"));
}

int ServerProcess::KillAndWait(int signal) {
  if (pid_ <= 0) return -1;
  kill(pid_, signal);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
  return status;
}

void ServerProcess::Signal(int signal) {
  if (pid_ > 0) kill(pid_, signal);
}

int ServerProcess::WaitForExit(int timeout_ms) {
  if (pid_ <= 0) return -1;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (true) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return status;
    }
    if (std::chrono::steady_clock::now() >= give_up) return -1;
    usleep(10000);
  }
}

ServerProcess::~ServerProcess() {
  KillAndWait(SIGKILL);
  close(stdout_fd_);
}

}  // namespace topos::testing
