// RocksDbJobWatch (bench/lib/rocksdb_job_watch.h): job bookkeeping from LOG
// lines written by hand (lines split across reads), then the LOG of a real
// RocksDB with 64 KiB memtables.
#include "bench/lib/rocksdb_job_watch.h"

#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include "gtest/gtest.h"
#include "rocksdb/db.h"
#include "tests/support/test_data.h"

namespace topos::bench {
namespace {

using topos::testing::ScratchDir;

std::string EventLine(int job, const std::string& event) {
  return "2026/12/18-19:13:21.122798 29807 EVENT_LOG_v1 {\"time_micros\": 1797621201118703, "
         "\"job\": " +
         std::to_string(job) + ", \"event\": \"" + event + "\", \"num_memtables\": 1}\n";
}

void Append(const ScratchDir& dir, const std::string& text) {
  std::ofstream(dir.path() / "LOG", std::ios::app) << text;
}

TEST(RocksDbJobWatchTest, StartedAndNotFinishedJobsAreRunning) {
  ScratchDir dir;
  RocksDbJobWatch watch(dir.path().string());
  watch.Poll();  // no LOG yet
  EXPECT_FALSE(watch.busy());
  Append(dir, "2026/12/18-19:13:20.933502 29807 [db/flush_job.cc:861] [default] [JOB 20] "
              "Flushing memtable\n" +
                  EventLine(20, "flush_started") + EventLine(21, "compaction_started"));
  watch.Poll();
  EXPECT_EQ(watch.running_flushes(), std::set<int64_t>{20});
  EXPECT_EQ(watch.running_compactions(), std::set<int64_t>{21});
  EXPECT_TRUE(watch.busy());

  // A line cut in the middle is read when its newline arrives.
  const std::string finished = EventLine(20, "flush_finished");
  Append(dir, finished.substr(0, 60));
  watch.Poll();
  EXPECT_EQ(watch.running_flushes().size(), 1u);
  Append(dir, finished.substr(60) + EventLine(21, "compaction_finished"));
  watch.Poll();
  EXPECT_FALSE(watch.busy());
  EXPECT_EQ(watch.flushes_started(), 1);
  EXPECT_EQ(watch.compactions_started(), 1);
  // A finished line for a job never seen starting changes nothing.
  Append(dir, EventLine(99, "flush_finished") + "not an event line \"job\": 5\n");
  watch.Poll();
  EXPECT_FALSE(watch.busy());
  EXPECT_FALSE(watch.WaitForRunningJob(std::chrono::milliseconds(5)));
}

bool Busy(rocksdb::DB* db) {
  for (const char* property :
       {"rocksdb.num-running-flushes", "rocksdb.num-running-compactions",
        "rocksdb.mem-table-flush-pending", "rocksdb.compaction-pending"}) {
    uint64_t value = 0;
    if (!db->GetIntProperty(property, &value) || value > 0) return true;
  }
  return false;
}

TEST(RocksDbJobWatchTest, SeesARealRocksDbFlushAndCompact) {
  ScratchDir dir;
  const std::string path = (dir.path() / "db").string();
  rocksdb::Options options;
  options.create_if_missing = true;
  options.write_buffer_size = 64 << 10;
  options.level0_file_num_compaction_trigger = 2;
  rocksdb::DB* raw = nullptr;
  ASSERT_TRUE(rocksdb::DB::Open(options, path, &raw).ok());
  std::unique_ptr<rocksdb::DB> db(raw);
  std::string value(4000, 'x');
  for (int i = 0; i < 400; ++i) {
    for (size_t j = 0; j < value.size(); ++j) value[j] = static_cast<char>('a' + (i * 7 + j * 13) % 26);
    ASSERT_TRUE(db->Put(rocksdb::WriteOptions(), std::to_string(i), value).ok());
  }
  // Until RocksDB has no flush or compaction running or pending (bounded).
  for (int i = 0; i < 1000 && Busy(db.get()); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_FALSE(Busy(db.get()));
  RocksDbJobWatch watch(path);
  watch.Poll();
  // 1.6 MB through 64 KiB memtables: many flushes, and compactions of their L0 files.
  EXPECT_GT(watch.flushes_started(), 5);
  EXPECT_GT(watch.compactions_started(), 0);
  EXPECT_FALSE(watch.busy()) << watch.running_flushes().size() << " flushes, "
                             << watch.running_compactions().size() << " compactions";
}

}  // namespace
}  // namespace topos::bench
