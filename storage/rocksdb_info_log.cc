#include "storage/rocksdb_info_log.h"

#include <fcntl.h>
#include <sys/syscall.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <vector>

#include "absl/strings/str_cat.h"

namespace topos::storage {
namespace {

class LineLogger : public rocksdb::Logger {
 public:
  explicit LineLogger(int fd) : fd_(fd) {}
  ~LineLogger() override { ::close(fd_); }

  using rocksdb::Logger::Logv;
  // One line: "2026/12/18-19:13:21.122798 <thread> <message>\n", RocksDB's
  // layout.
  void Logv(const char* format, va_list ap) override {
    timeval now;
    ::gettimeofday(&now, nullptr);
    tm local;
    const time_t seconds = now.tv_sec;
    ::localtime_r(&seconds, &local);
    char stack[4096];
    std::vector<char> heap;
    char* line = stack;
    size_t capacity = sizeof(stack);
    while (true) {
      int n = std::snprintf(line, capacity, "%04d/%02d/%02d-%02d:%02d:%02d.%06ld %ld ",
                            local.tm_year + 1900, local.tm_mon + 1, local.tm_mday, local.tm_hour,
                            local.tm_min, local.tm_sec, static_cast<long>(now.tv_usec),
                            static_cast<long>(::syscall(SYS_gettid)));
      if (n < 0 || static_cast<size_t>(n) >= capacity) return;
      va_list copy;
      va_copy(copy, ap);
      const int body = std::vsnprintf(line + n, capacity - n, format, copy);
      va_end(copy);
      if (body < 0) return;
      size_t length = static_cast<size_t>(n) + static_cast<size_t>(body);
      if (length + 1 < capacity) {
        if (length == 0 || line[length - 1] != '\n') line[length++] = '\n';
        Write(line, length);
        return;
      }
      heap.resize(length + 2);  // one more pass with room for the whole line
      line = heap.data();
      capacity = heap.size();
    }
  }

 private:
  void Write(const char* data, size_t length) {
    while (length > 0) {
      const ssize_t written = ::write(fd_, data, length);
      if (written < 0 && errno == EINTR) continue;
      if (written <= 0) return;  // a full disk: the line is lost, RocksDB goes on
      data += written;
      length -= static_cast<size_t>(written);
    }
  }

  const int fd_;
};

}  // namespace

absl::StatusOr<std::shared_ptr<rocksdb::Logger>> OpenInfoLog(const std::string& db_dir) {
  const std::filesystem::path log = std::filesystem::path(db_dir) / "LOG";
  std::error_code ec;
  if (std::filesystem::exists(log, ec)) {
    timeval now;
    ::gettimeofday(&now, nullptr);
    const int64_t micros = int64_t{now.tv_sec} * 1000000 + now.tv_usec;
    std::filesystem::rename(log, std::filesystem::path(db_dir) / absl::StrCat("LOG.old.", micros),
                            ec);
    if (ec) return absl::UnavailableError("cannot rename the RocksDB LOG: " + ec.message());
  }
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    return absl::UnavailableError(absl::StrCat("cannot open ", log.string(), ": ",
                                               std::strerror(errno)));
  }
  return std::shared_ptr<rocksdb::Logger>(std::make_shared<LineLogger>(fd));
}

}  // namespace topos::storage
