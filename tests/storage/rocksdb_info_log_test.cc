// The line-by-line RocksDB LOG (storage/rocksdb_info_log.h): lines survive a
// SIGKILL of the process that logged them, an old LOG is kept as
// LOG.old.*, long lines stay whole, and a MapStore writes its RocksDB LOG
// through it.
#include "storage/rocksdb_info_log.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "absl/strings/match.h"
#include "gtest/gtest.h"
#include "rocksdb/env.h"
#include "storage/map_store.h"
#include "tests/support/test_data.h"

namespace topos::storage {
namespace {

using topos::testing::ScratchDir;

std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream file(path);
  return std::string((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
}

TEST(RocksDbInfoLogTest, ALineLoggedBeforeASigkillIsInTheFile) {
  ScratchDir dir;
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto log = OpenInfoLog(dir.path().string());
    if (!log.ok()) ::_exit(2);
    rocksdb::Log(rocksdb::InfoLogLevel::INFO_LEVEL, *log, "[JOB %d] the last words before the kill", 7);
    ::raise(SIGKILL);
    ::_exit(3);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << status;
  const std::string text = ReadFile(dir.path() / "LOG");
  EXPECT_TRUE(absl::StrContains(text, "[JOB 7] the last words before the kill\n")) << text;
}

TEST(RocksDbInfoLogTest, KeepsTheOldLogAndWritesLongLinesWhole) {
  ScratchDir dir;
  std::ofstream(dir.path() / "LOG") << "the previous run\n";
  {
    auto log = OpenInfoLog(dir.path().string());
    ASSERT_TRUE(log.ok()) << log.status();
    const std::string long_value(10000, 'v');
    rocksdb::Log(rocksdb::InfoLogLevel::INFO_LEVEL, *log, "long %s end", long_value.c_str());
    rocksdb::Log(rocksdb::InfoLogLevel::INFO_LEVEL, *log, "with its own newline\n");
  }
  int old_logs = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    const std::string name = entry.path().filename().string();
    if (!absl::StartsWith(name, "LOG.old.")) continue;
    ++old_logs;
    EXPECT_EQ(ReadFile(entry.path()), "the previous run\n");
  }
  EXPECT_EQ(old_logs, 1);
  const std::string text = ReadFile(dir.path() / "LOG");
  EXPECT_TRUE(absl::StrContains(text, " long " + std::string(10000, 'v') + " end\n"));
  EXPECT_TRUE(absl::StrContains(text, "with its own newline\n"));
  EXPECT_FALSE(absl::StrContains(text, "\n\n"));
  EXPECT_FALSE(absl::StrContains(text, "previous run"));
}

TEST(RocksDbInfoLogTest, AMapStoreLogsThroughIt) {
  ScratchDir dir;
  const std::filesystem::path db = dir.path() / "db";
  {
    auto store = MapStore::Open(db.string(), MapStoreOptions());
    ASSERT_TRUE(store.ok()) << store.status();
    // While the store is open: RocksDB's start-up lines are in the file
    // already (its own logger would hold them in memory).
    EXPECT_TRUE(absl::StrContains(ReadFile(db / "LOG"), "RocksDB version"));
  }
  auto again = MapStore::Open(db.string(), MapStoreOptions());
  ASSERT_TRUE(again.ok()) << again.status();
  bool old_log = false;
  for (const auto& entry : std::filesystem::directory_iterator(db)) {
    old_log |= absl::StartsWith(entry.path().filename().string(), "LOG.old.");
  }
  EXPECT_TRUE(old_log);
}

}  // namespace
}  // namespace topos::storage
