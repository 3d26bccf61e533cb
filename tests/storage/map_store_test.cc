// MapStore over a real RocksDB in a scratch directory.
#include "storage/map_store.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "gtest/gtest.h"
#include "rocksdb/db.h"
#include "storage/record_envelope.h"
#include "tests/support/test_data.h"

namespace topos::storage {
namespace {

using topos::testing::ScratchDir;
using topos::v1::RECORD_KIND_EVENT;
using topos::v1::RECORD_KIND_PLACE;
using topos::v1::RECORD_KIND_SESSION;
using topos::v1::RECORD_KIND_THUMBNAIL;
using topos::v1::RECORD_KIND_TREE;

std::string DbPath(const ScratchDir& dir) { return (dir.path() / "db").string(); }

std::unique_ptr<MapStore> OpenOrDie(const std::string& path) {
  absl::StatusOr<std::unique_ptr<MapStore>> store = MapStore::Open(path, MapStoreOptions());
  EXPECT_TRUE(store.ok()) << store.status();
  return store.ok() ? std::move(*store) : nullptr;
}

topos::v1::Map MakeMap(const std::string& id) {
  topos::v1::Map map;
  map.set_name("maps/" + id);
  map.set_display_name("Map " + id);
  map.set_descriptor_fingerprint(0x1234567890abcdefULL);
  map.mutable_config()->mutable_camera()->set_working_width(640);
  return map;
}

// Opens the raw DB with every column family, for tampering and key counts.
class RawDb {
 public:
  explicit RawDb(const std::string& path) {
    std::vector<std::string> families;
    EXPECT_TRUE(rocksdb::DB::ListColumnFamilies(rocksdb::DBOptions(), path, &families).ok());
    std::vector<rocksdb::ColumnFamilyDescriptor> descriptors;
    for (const std::string& f : families)
      descriptors.emplace_back(f, rocksdb::ColumnFamilyOptions());
    rocksdb::DB* raw = nullptr;
    rocksdb::Status s = rocksdb::DB::Open(rocksdb::DBOptions(), path, descriptors, &handles_, &raw);
    EXPECT_TRUE(s.ok()) << s.ToString();
    db_.reset(raw);
    names_ = families;
  }
  ~RawDb() {
    for (auto* h : handles_) db_->DestroyColumnFamilyHandle(h);
  }
  rocksdb::ColumnFamilyHandle* Family(const std::string& name) {
    for (size_t i = 0; i < names_.size(); ++i) {
      if (names_[i] == name) return handles_[i];
    }
    ADD_FAILURE() << "no family " << name;
    return nullptr;
  }
  rocksdb::DB* db() { return db_.get(); }
  // Keys in every family that equal `exact` or start with `prefix`.
  int CountKeys(const std::string& exact, const std::string& prefix) {
    int count = 0;
    for (auto* h : handles_) {
      std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(rocksdb::ReadOptions(), h));
      for (it->SeekToFirst(); it->Valid(); it->Next()) {
        const std::string key = it->key().ToString();
        if (key == exact || key.rfind(prefix, 0) == 0) ++count;
      }
    }
    return count;
  }

 private:
  std::unique_ptr<rocksdb::DB> db_;
  std::vector<rocksdb::ColumnFamilyHandle*> handles_;
  std::vector<std::string> names_;
};

TEST(MapStoreTest, CreateGetListDelete) {
  ScratchDir dir;
  auto store = OpenOrDie(DbPath(dir));
  ASSERT_NE(store, nullptr);
  for (const char* id : {"charlie", "alpha", "bravo"}) {
    ASSERT_TRUE(store->CreateMap(id, MakeMap(id), "").ok());
  }
  EXPECT_EQ(store->CreateMap("alpha", MakeMap("alpha"), "").code(),
            absl::StatusCode::kAlreadyExists);

  absl::StatusOr<topos::v1::Map> got = store->GetMap("bravo");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->display_name(), "Map bravo");
  EXPECT_EQ(got->descriptor_fingerprint(), 0x1234567890abcdefULL);
  EXPECT_EQ(store->GetMap("delta").status().code(), absl::StatusCode::kNotFound);

  auto page1 = store->ListMaps("", 2);
  ASSERT_TRUE(page1.ok());
  ASSERT_EQ(page1->size(), 2u);
  EXPECT_EQ((*page1)[0].first, "alpha");
  EXPECT_EQ((*page1)[1].first, "bravo");
  auto page2 = store->ListMaps("bravo", 2);
  ASSERT_TRUE(page2.ok());
  ASSERT_EQ(page2->size(), 1u);
  EXPECT_EQ((*page2)[0].first, "charlie");

  ASSERT_TRUE(store->DeleteMap("alpha").ok());
  EXPECT_EQ(store->GetMap("alpha").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store->DeleteMap("alpha").code(), absl::StatusCode::kNotFound);
}

TEST(MapStoreTest, RequestIdFindsTheCreatedMap) {
  ScratchDir dir;
  auto store = OpenOrDie(DbPath(dir));
  ASSERT_TRUE(store->CreateMap("alpha", MakeMap("alpha"), "req-1").ok());
  auto found = store->FindMapByRequestId("req-1");
  ASSERT_TRUE(found.ok());
  ASSERT_TRUE(found->has_value());
  EXPECT_EQ(**found, "alpha");
  EXPECT_FALSE(store->FindMapByRequestId("req-2")->has_value());
  ASSERT_TRUE(store->DeleteMap("alpha").ok());
  EXPECT_FALSE(store->FindMapByRequestId("req-1")->has_value());
}

TEST(MapStoreTest, RecordsRoundTripAcrossReopen) {
  ScratchDir dir;
  {
    auto store = OpenOrDie(DbPath(dir));
    ASSERT_TRUE(store->CreateMap("m", MakeMap("m"), "").ok());
    MapWriteBatch batch;
    batch.map_id = "m";
    topos::v1::Map updated = MakeMap("m");
    updated.set_place_count(2);
    batch.map = updated;
    batch.writes.push_back({RECORD_KIND_PLACE, "00000001", std::string("place one")});
    batch.writes.push_back({RECORD_KIND_PLACE, "00000002", std::string("place\0two", 9)});
    batch.writes.push_back({RECORD_KIND_TREE, "tree", std::string("tree blob")});
    batch.writes.push_back({RECORD_KIND_SESSION, "s1", std::string("session")});
    ASSERT_TRUE(store->Write(batch).ok());

    MapWriteBatch deletion;
    deletion.map_id = "m";
    deletion.writes.push_back({RECORD_KIND_SESSION, "s1", std::nullopt});
    ASSERT_TRUE(store->Write(deletion).ok());
  }
  auto store = OpenOrDie(DbPath(dir));
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->GetMap("m")->place_count(), 2);
  auto places = store->ListRecords("m", RECORD_KIND_PLACE, "", 0);
  ASSERT_TRUE(places.ok()) << places.status();
  ASSERT_EQ(places->size(), 2u);
  EXPECT_EQ((*places)[0].key, "00000001");
  EXPECT_EQ((*places)[0].value, "place one");
  EXPECT_EQ((*places)[1].value, std::string("place\0two", 9));
  auto after = store->ListRecords("m", RECORD_KIND_PLACE, "00000001", 10);
  ASSERT_TRUE(after.ok());
  ASSERT_EQ(after->size(), 1u);
  EXPECT_EQ((*after)[0].key, "00000002");
  auto tree = store->GetRecord("m", RECORD_KIND_TREE, "tree");
  ASSERT_TRUE(tree.ok());
  EXPECT_EQ(tree->value_or(""), "tree blob");
  EXPECT_FALSE(store->GetRecord("m", RECORD_KIND_SESSION, "s1")->has_value());
}

TEST(MapStoreTest, WriteToUnknownMapIsNotFoundAndBadKindIsInvalid) {
  ScratchDir dir;
  auto store = OpenOrDie(DbPath(dir));
  MapWriteBatch batch;
  batch.map_id = "ghost";
  batch.writes.push_back({RECORD_KIND_PLACE, "1", std::string("x")});
  EXPECT_EQ(store->Write(batch).code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(store->CreateMap("m", MakeMap("m"), "").ok());
  batch.map_id = "m";
  batch.writes.push_back({topos::v1::RECORD_KIND_UNSPECIFIED, "1", std::string("x")});
  EXPECT_EQ(store->Write(batch).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(store->GetRecord("m", RECORD_KIND_PLACE, "1")->has_value())
      << "a rejected batch must write nothing";
}

TEST(MapStoreTest, MapsWithSharedPrefixesStayApart) {
  ScratchDir dir;
  auto store = OpenOrDie(DbPath(dir));
  for (const char* id : {"a", "a-b", "ab"}) {
    ASSERT_TRUE(store->CreateMap(id, MakeMap(id), "").ok());
    MapWriteBatch batch;
    batch.map_id = id;
    batch.writes.push_back({RECORD_KIND_PLACE, "1", std::string(id)});
    ASSERT_TRUE(store->Write(batch).ok());
  }
  auto records = store->ListRecords("a", RECORD_KIND_PLACE, "", 0);
  ASSERT_TRUE(records.ok());
  ASSERT_EQ(records->size(), 1u);
  EXPECT_EQ((*records)[0].value, "a");
}

TEST(MapStoreTest, DeleteMapRemovesEveryKeyAndLeavesOthers) {
  ScratchDir dir;
  const std::string path = DbPath(dir);
  {
    auto store = OpenOrDie(path);
    for (const char* id : {"doomed", "kept"}) {
      ASSERT_TRUE(store->CreateMap(id, MakeMap(id), std::string("req-") + id).ok());
      MapWriteBatch batch;
      batch.map_id = id;
      for (auto kind : {RECORD_KIND_PLACE, RECORD_KIND_TREE, RECORD_KIND_SESSION, RECORD_KIND_EVENT,
                        RECORD_KIND_THUMBNAIL}) {
        batch.writes.push_back({kind, "k1", std::string("v")});
        batch.writes.push_back({kind, "k2", std::string("v")});
      }
      ASSERT_TRUE(store->Write(batch).ok());
    }
    EXPECT_EQ(*store->CountKeys("doomed"), 11);
    ASSERT_TRUE(store->DeleteMap("doomed").ok());
    EXPECT_EQ(*store->CountKeys("doomed"), 0);
    EXPECT_EQ(*store->CountKeys("kept"), 11);
  }
  // Look at the raw DB too, without the store's own accounting.
  RawDb raw(path);
  EXPECT_EQ(raw.CountKeys("doomed", "doomed/"), 0);
  EXPECT_EQ(raw.CountKeys("kept", "kept/"), 11);
  EXPECT_EQ(raw.CountKeys("request/req-doomed", "map_request/doomed"), 0);
}

TEST(MapStoreTest, GarbledOrTruncatedValueIsDataLoss) {
  ScratchDir dir;
  const std::string path = DbPath(dir);
  {
    auto store = OpenOrDie(path);
    ASSERT_TRUE(store->CreateMap("m", MakeMap("m"), "").ok());
    MapWriteBatch batch;
    batch.map_id = "m";
    batch.writes.push_back({RECORD_KIND_PLACE, "1", std::string("a place record")});
    batch.writes.push_back({RECORD_KIND_PLACE, "2", std::string("another place")});
    ASSERT_TRUE(store->Write(batch).ok());
  }
  {
    RawDb raw(path);
    std::string value;
    ASSERT_TRUE(raw.db()->Get(rocksdb::ReadOptions(), raw.Family("places"), "m/1", &value).ok());
    value[value.size() - 1] ^= 0x01;  // one flipped bit
    ASSERT_TRUE(raw.db()->Put(rocksdb::WriteOptions(), raw.Family("places"), "m/1", value).ok());
    ASSERT_TRUE(raw.db()->Get(rocksdb::ReadOptions(), raw.Family("maps"), "m", &value).ok());
    value.resize(value.size() / 2);  // truncated
    ASSERT_TRUE(raw.db()->Put(rocksdb::WriteOptions(), raw.Family("maps"), "m", value).ok());
  }
  auto store = OpenOrDie(path);
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->GetRecord("m", RECORD_KIND_PLACE, "1").status().code(),
            absl::StatusCode::kDataLoss);
  EXPECT_TRUE(store->GetRecord("m", RECORD_KIND_PLACE, "2").ok());
  EXPECT_EQ(store->ListRecords("m", RECORD_KIND_PLACE, "", 0).status().code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(store->GetMap("m").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(store->ListMaps("", 10).status().code(), absl::StatusCode::kDataLoss);
}

TEST(MapStoreTest, NewerSchemaVersionIsFailedPrecondition) {
  ScratchDir dir;
  const std::string path = DbPath(dir);
  { ASSERT_NE(OpenOrDie(path), nullptr); }
  {
    RawDb raw(path);
    ASSERT_TRUE(raw.db()
                    ->Put(rocksdb::WriteOptions(), raw.Family("meta"), "schema_version",
                          SealRecord(std::to_string(kSchemaVersion + 1)))
                    .ok());
  }
  auto store = MapStore::Open(path, MapStoreOptions());
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(store.status().message().find("schema version"), std::string::npos);
}

TEST(MapStoreTest, CorruptSchemaRecordIsDataLoss) {
  ScratchDir dir;
  const std::string path = DbPath(dir);
  { ASSERT_NE(OpenOrDie(path), nullptr); }
  {
    RawDb raw(path);
    ASSERT_TRUE(
        raw.db()->Put(rocksdb::WriteOptions(), raw.Family("meta"), "schema_version", "zz").ok());
  }
  auto store = MapStore::Open(path, MapStoreOptions());
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kDataLoss);
}

TEST(MapStoreTest, UnknownColumnFamilyIsFailedPrecondition) {
  ScratchDir dir;
  const std::string path = DbPath(dir);
  { ASSERT_NE(OpenOrDie(path), nullptr); }
  {
    RawDb raw(path);
    rocksdb::ColumnFamilyHandle* handle = nullptr;
    ASSERT_TRUE(raw.db()
                    ->CreateColumnFamily(rocksdb::ColumnFamilyOptions(), "from_the_future", &handle)
                    .ok());
    raw.db()->DestroyColumnFamilyHandle(handle);
  }
  auto store = MapStore::Open(path, MapStoreOptions());
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(MapStoreTest, TheRetiredSubplacesFamilyIsDroppedAndTheRestKept) {
  ScratchDir dir;
  const std::string path = DbPath(dir);
  {
    auto store = OpenOrDie(path);
    ASSERT_TRUE(store->CreateMap("m", MakeMap("m"), "").ok());
    MapWriteBatch batch;
    batch.map_id = "m";
    batch.writes.push_back({RECORD_KIND_PLACE, "1", std::string("p1")});
    ASSERT_TRUE(store->Write(batch).ok());
  }
  {
    // A DB made by a build that still created the (never written)
    // subplaces family.
    RawDb raw(path);
    rocksdb::ColumnFamilyHandle* handle = nullptr;
    ASSERT_TRUE(
        raw.db()->CreateColumnFamily(rocksdb::ColumnFamilyOptions(), "subplaces", &handle).ok());
    raw.db()->DestroyColumnFamilyHandle(handle);
  }
  {
    auto store = OpenOrDie(path);
    ASSERT_NE(store, nullptr);
    EXPECT_EQ(store->GetRecord("m", RECORD_KIND_PLACE, "1")->value_or(""), "p1");
  }
  std::vector<std::string> families;
  ASSERT_TRUE(rocksdb::DB::ListColumnFamilies(rocksdb::DBOptions(), path, &families).ok());
  EXPECT_EQ(std::count(families.begin(), families.end(), "subplaces"), 0);
  EXPECT_EQ(std::count(families.begin(), families.end(), "places"), 1);
}

TEST(MapStoreTest, ADbFromBeforeThumbnailsOpensAndGainsTheFamily) {
  ScratchDir dir;
  const std::string path = DbPath(dir);
  {
    auto store = OpenOrDie(path);
    ASSERT_TRUE(store->CreateMap("m", MakeMap("m"), "").ok());
    MapWriteBatch batch;
    batch.map_id = "m";
    batch.writes.push_back({RECORD_KIND_PLACE, "1", std::string("p1")});
    ASSERT_TRUE(store->Write(batch).ok());
  }
  {
    // What a build before RECORD_KIND_THUMBNAIL left: no thumbnails family.
    RawDb raw(path);
    ASSERT_TRUE(raw.db()->DropColumnFamily(raw.Family("thumbnails")).ok());
  }
  std::vector<std::string> families;
  ASSERT_TRUE(rocksdb::DB::ListColumnFamilies(rocksdb::DBOptions(), path, &families).ok());
  ASSERT_EQ(std::count(families.begin(), families.end(), "thumbnails"), 0);
  {
    auto store = OpenOrDie(path);
    ASSERT_NE(store, nullptr);
    EXPECT_EQ(store->GetRecord("m", RECORD_KIND_PLACE, "1")->value_or(""), "p1");
    EXPECT_FALSE(store->GetRecord("m", RECORD_KIND_THUMBNAIL, "1")->has_value());
    MapWriteBatch batch;
    batch.map_id = "m";
    batch.writes.push_back({RECORD_KIND_THUMBNAIL, "1", std::string("jpeg")});
    ASSERT_TRUE(store->Write(batch).ok());
    EXPECT_EQ(store->GetRecord("m", RECORD_KIND_THUMBNAIL, "1")->value_or(""), "jpeg");
  }
}

TEST(MapStoreTest, SecondOpenOfTheSameDirectoryIsRefused) {
  ScratchDir dir;
  auto first = OpenOrDie(DbPath(dir));
  ASSERT_NE(first, nullptr);
  auto second = MapStore::Open(DbPath(dir), MapStoreOptions());
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition) << second.status();
}

TEST(MapStoreTest, ExportImportCopiesEveryRecord) {
  ScratchDir dir;
  auto store = OpenOrDie(DbPath(dir));
  ASSERT_TRUE(store->CreateMap("src", MakeMap("src"), "").ok());
  MapWriteBatch batch;
  batch.map_id = "src";
  batch.writes.push_back({RECORD_KIND_PLACE, "1", std::string("p1")});
  batch.writes.push_back({RECORD_KIND_TREE, "tree", std::string("t")});
  ASSERT_TRUE(store->Write(batch).ok());
  auto archive = store->ExportMap("src");
  ASSERT_TRUE(archive.ok()) << archive.status();
  EXPECT_EQ(archive->records_size(), 2);
  ASSERT_TRUE(store->ImportMap("copy", "maps/copy", *archive).ok());
  EXPECT_EQ(store->GetMap("copy")->name(), "maps/copy");
  EXPECT_EQ(store->GetRecord("copy", RECORD_KIND_PLACE, "1")->value_or(""), "p1");
  EXPECT_EQ(store->ImportMap("copy", "maps/copy", *archive).code(),
            absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store->ExportMap("ghost").status().code(), absl::StatusCode::kNotFound);
}

int CountFiles(const std::string& dir, const std::string& suffix) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    n += absl::EndsWith(entry.path().filename().string(), suffix);
  }
  return n;
}

// ServerConfig.rocksdb_write_buffer_bytes / rocksdb_level0_compaction_trigger
// reach every column family: 1 MiB of records flushes SST files with 64 KiB
// memtables (RocksDB's 64 MiB default flushes none), the OPTIONS file RocksDB
// writes says so, and everything reads back after a reopen with defaults.
TEST(MapStoreTest, SmallWriteBuffersFlushEveryColumnFamilyAndLoseNothing) {
  ScratchDir dir;
  constexpr int kRecords = 64;
  {
    MapStoreOptions options;
    options.write_buffer_bytes = 64 << 10;
    options.level0_compaction_trigger = 2;
    auto store = MapStore::Open(DbPath(dir), options);
    ASSERT_TRUE(store.ok()) << store.status();
    ASSERT_TRUE((*store)->CreateMap("m", MakeMap("m"), "").ok());
    for (int i = 0; i < kRecords; ++i) {
      MapWriteBatch batch;
      batch.map_id = "m";
      batch.sync = false;
      std::string value(16 << 10, '\0');
      for (size_t j = 0; j < value.size(); ++j) value[j] = static_cast<char>((i * 131 + j * 7) % 251);
      batch.writes.push_back({RECORD_KIND_PLACE, absl::StrFormat("%08d", i), value});
      ASSERT_TRUE((*store)->Write(batch).ok());
    }
  }
  EXPECT_GT(CountFiles(DbPath(dir), ".sst"), 0);
  std::string latest_options;
  for (const auto& entry : std::filesystem::directory_iterator(DbPath(dir))) {
    const std::string name = entry.path().filename().string();
    if (absl::StartsWith(name, "OPTIONS-") && name > latest_options) latest_options = name;
  }
  ASSERT_FALSE(latest_options.empty());
  std::ifstream file(std::filesystem::path(DbPath(dir)) / latest_options);
  const std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  const auto count = [&text](const std::string& needle) {
    int n = 0;
    for (size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
    return n;
  };
  const int families = count("[CFOptions \"");
  EXPECT_GT(families, 3);
  EXPECT_EQ(count("write_buffer_size=65536\n"), families);
  EXPECT_EQ(count("level0_file_num_compaction_trigger=2\n"), families);

  auto store = OpenOrDie(DbPath(dir));
  ASSERT_NE(store, nullptr);
  auto places = store->ListRecords("m", RECORD_KIND_PLACE, "", 0);
  ASSERT_TRUE(places.ok()) << places.status();
  EXPECT_EQ(places->size(), static_cast<size_t>(kRecords));
}

}  // namespace
}  // namespace topos::storage
