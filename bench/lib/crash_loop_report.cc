// The crash loop's report as JSON, and the child process it runs between a
// kill and a restart (bench/lib/crash_loop.h).
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "bench/lib/crash_loop.h"
#include "bench/lib/json_string.h"

namespace topos::bench {

int RunAndCapture(const std::vector<std::string>& argv, std::string* output) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return -1;
  std::vector<std::string> args = argv;
  std::vector<char*> raw;
  for (std::string& arg : args) raw.push_back(arg.data());
  raw.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return -1;
  }
  if (pid == 0) {
    ::dup2(fds[1], STDOUT_FILENO);
    ::dup2(fds[1], STDERR_FILENO);
    ::execv(raw[0], raw.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  char buffer[4096];
  ssize_t n;
  while ((n = ::read(fds[0], buffer, sizeof(buffer))) > 0) output->append(buffer, n);
  ::close(fds[0]);
  int wait_status = 0;
  ::waitpid(pid, &wait_status, 0);
  return wait_status;
}

std::string CrashLoopReportJson(const CrashLoopReport& r) {
  std::string violations;
  for (const std::string& v : r.violations) {
    absl::StrAppend(&violations, violations.empty() ? "" : ",", JsonString(v));
  }
  return absl::StrCat(
      "{\"seed\":", r.seed, ",\"kills\":", r.kills, ",\"restarts\":", r.restarts,
      ",\"kills_during_import\":", r.kills_during_import,
      ",\"kills_during_delete\":", r.kills_during_delete,
      ",\"kills_during_export\":", r.kills_during_export,
      ",\"kills_in_flush\":", r.kills_in_flush, ",\"kills_in_compaction\":", r.kills_in_compaction,
      ",\"kills_outside_jobs\":", r.kills_outside_jobs,
      ",\"flushes_started\":", r.flushes_started,
      ",\"compactions_started\":", r.compactions_started,
      ",\"sessions_resumed\":", r.sessions_resumed, ",\"sessions_opened\":", r.sessions_opened,
      ",\"frames_sent\":", r.frames_sent, ",\"frames_acknowledged\":", r.frames_acknowledged,
      ",\"resent_frames_checked\":", r.resent_frames_checked,
      ",\"place_checks\":", r.place_checks, ",\"places_announced\":", r.places_announced,
      ",\"imports_acknowledged\":", r.imports_acknowledged,
      ",\"deletes_acknowledged\":", r.deletes_acknowledged,
      ",\"data_dir_checks\":", r.data_dir_checks, ",\"violations\":[", violations, "]}");
}

}  // namespace topos::bench
