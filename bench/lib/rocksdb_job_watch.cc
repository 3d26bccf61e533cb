#include "bench/lib/rocksdb_job_watch.h"

#include <fcntl.h>
#include <unistd.h>

#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/string_view.h"

namespace topos::bench {
namespace {

// The value of `"key": ` in an EVENT_LOG_v1 line: a number, or a string
// without its quotes; empty when the key is absent.
absl::string_view JsonValue(absl::string_view line, absl::string_view key) {
  const std::string needle = "\"" + std::string(key) + "\": ";
  const size_t at = line.find(needle);
  if (at == absl::string_view::npos) return {};
  absl::string_view value = line.substr(at + needle.size());
  if (!value.empty() && value.front() == '"') {
    value.remove_prefix(1);
    return value.substr(0, value.find('"'));
  }
  return value.substr(0, value.find_first_of(",}"));
}

}  // namespace

RocksDbJobWatch::RocksDbJobWatch(const std::string& db_dir) : log_path_(db_dir + "/LOG") {}

void RocksDbJobWatch::Poll() {
  const int fd = ::open(log_path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  char buffer[1 << 16];
  while (true) {
    const ssize_t n = ::pread(fd, buffer, sizeof(buffer), static_cast<off_t>(offset_));
    if (n <= 0) break;
    offset_ += static_cast<uint64_t>(n);
    partial_.append(buffer, static_cast<size_t>(n));
    size_t start = 0;
    for (size_t end = partial_.find('\n'); end != std::string::npos;
         end = partial_.find('\n', start)) {
      ParseLine(partial_.substr(start, end - start));
      start = end + 1;
    }
    partial_.erase(0, start);
  }
  ::close(fd);
}

bool RocksDbJobWatch::WaitForRunningJob(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    Poll();
    if (busy()) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

void RocksDbJobWatch::ParseLine(const std::string& line) {
  if (line.find("EVENT_LOG_v1") == std::string::npos) return;
  int64_t job = 0;
  if (!absl::SimpleAtoi(JsonValue(line, "job"), &job)) return;
  const absl::string_view event = JsonValue(line, "event");
  if (event == "flush_started") {
    ++flushes_started_;
    running_flushes_.insert(job);
  } else if (event == "flush_finished") {
    running_flushes_.erase(job);
  } else if (event == "compaction_started") {
    ++compactions_started_;
    running_compactions_.insert(job);
  } else if (event == "compaction_finished") {
    running_compactions_.erase(job);
  }
}

}  // namespace topos::bench
