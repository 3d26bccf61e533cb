#include "bench/lib/spawned_server.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace topos::bench {

absl::StatusOr<std::unique_ptr<SpawnedServer>> SpawnedServer::Start(
    const std::string& binary, const std::string& data_dir,
    const std::vector<std::string>& extra_flags, int startup_timeout_ms) {
  if (::access(binary.c_str(), X_OK) != 0) {
    return absl::NotFoundError(absl::StrCat("server binary ", binary, " is not executable"));
  }
  std::vector<std::string> args = {binary, "--listen", "127.0.0.1:0", "--data-dir", data_dir};
  args.insert(args.end(), extra_flags.begin(), extra_flags.end());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return absl::InternalError("pipe2 failed");
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return absl::InternalError("fork failed");
  }
  if (pid == 0) {
    ::dup2(fds[1], STDOUT_FILENO);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  auto server = std::unique_ptr<SpawnedServer>(new SpawnedServer(pid, fds[0], 0));

  std::string out;
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(startup_timeout_ms);
  const std::string marker = "listening on port ";
  while (std::chrono::steady_clock::now() < deadline) {
    pollfd p{fds[0], POLLIN, 0};
    if (::poll(&p, 1, 100) > 0) {
      char buffer[512];
      const ssize_t n = ::read(fds[0], buffer, sizeof(buffer));
      if (n <= 0) break;  // the server closed stdout: it exited
      out.append(buffer, static_cast<size_t>(n));
      const size_t at = out.find(marker);
      if (at != std::string::npos) {
        const size_t begin = at + marker.size();
        const size_t end = out.find_first_not_of("0123456789", begin);
        if (end != std::string::npos) {
          int port = 0;
          if (absl::SimpleAtoi(out.substr(begin, end - begin), &port) && port > 0) {
            server->port_ = port;
            return server;
          }
        }
      }
    }
  }
  return absl::UnavailableError(
      absl::StrCat("server ", binary, " announced no port; its output: '", out, "'"));
}

int SpawnedServer::KillAndWait(int signal) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, signal);
  int wait_status = 0;
  const pid_t reaped = ::waitpid(pid_, &wait_status, 0);
  pid_ = 0;
  return reaped > 0 ? wait_status : -1;
}

SpawnedServer::~SpawnedServer() {
  if (stdout_fd_ >= 0) ::close(stdout_fd_);
  if (pid_ <= 0) return;
  ::kill(pid_, SIGTERM);
  for (int i = 0; i < 100; ++i) {
    if (::waitpid(pid_, nullptr, WNOHANG) == pid_) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, nullptr, 0);
}

}  // namespace topos::bench
