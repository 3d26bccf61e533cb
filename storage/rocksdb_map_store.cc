// The RocksDB implementation of MapStore (see map_store.h).
//
// Column families: maps (key = map id), one per RecordKind (key =
// "{map_id}/{key}"), and meta (schema version, request-id index). A retired
// family (a kind no build writes any more) is dropped when a DB that still
// has it is opened.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "base/status_macros.h"
#include "rocksdb/db.h"
#include "rocksdb/options.h"
#include "rocksdb/utilities/options_util.h"
#include "rocksdb/write_batch.h"
#include "storage/disk_space_guard.h"
#include "storage/map_store.h"
#include "storage/record_envelope.h"
#include "storage/rocksdb_info_log.h"

namespace topos::storage {
namespace {

using topos::v1::RecordKind;

constexpr char kMapsFamily[] = "maps";
constexpr char kMetaFamily[] = "meta";
constexpr char kSchemaVersionKey[] = "schema_version";
constexpr char kRequestPrefix[] = "request/";         // request id -> map id
constexpr char kMapRequestPrefix[] = "map_request/";  // map id -> request id

// The record kinds, their column families, in a fixed order.
struct KindFamily {
  RecordKind kind;
  const char* family;
};
constexpr KindFamily kKindFamilies[] = {
    {topos::v1::RECORD_KIND_PLACE, "places"},
    {topos::v1::RECORD_KIND_TREE, "tree"},
    {topos::v1::RECORD_KIND_SESSION, "sessions"},
    {topos::v1::RECORD_KIND_EVENT, "events"},
    // Added after the others: a DB from before it gets the family (empty)
    // when opened.
    {topos::v1::RECORD_KIND_THUMBNAIL, "thumbnails"},
};
// Families of retired kinds: "subplaces" (kind 2) was created by every DB
// but never written; subplaces live inside their place's record.
constexpr const char* kRetiredFamilies[] = {"subplaces"};

absl::Status FromRocks(const rocksdb::Status& status, const std::string& what) {
  if (status.ok()) return absl::OkStatus();
  const std::string message = absl::StrCat(what, ": ", status.ToString());
  if (status.IsCorruption()) return absl::DataLossError(message);
  if (status.IsNoSpace()) return absl::ResourceExhaustedError(message);
  if (status.IsNotFound()) return absl::NotFoundError(message);
  if (status.IsInvalidArgument()) return absl::FailedPreconditionError(message);
  if (status.IsIOError() && status.ToString().find("lock") != std::string::npos) {
    return absl::FailedPreconditionError(
        absl::StrCat(what, ": the data directory is in use by another process"));
  }
  return absl::UnavailableError(message);
}

// "{map_id}/" and its exclusive upper bound "{map_id}0" ('0' follows '/').
std::string MapPrefix(const std::string& map_id) { return absl::StrCat(map_id, "/"); }
std::string MapPrefixEnd(const std::string& map_id) { return absl::StrCat(map_id, "0"); }

class RocksDbMapStore final : public MapStore {
 public:
  static absl::StatusOr<std::unique_ptr<MapStore>> Open(const std::string& path,
                                                        const MapStoreOptions& options);
  ~RocksDbMapStore() override;

  absl::Status CreateMap(const std::string& map_id, const topos::v1::Map& map,
                         const std::string& request_id) override;
  absl::StatusOr<std::optional<std::string>> FindMapByRequestId(
      const std::string& request_id) override;
  absl::StatusOr<topos::v1::Map> GetMap(const std::string& map_id) override;
  absl::StatusOr<std::vector<std::pair<std::string, topos::v1::Map>>> ListMaps(
      const std::string& after_map_id, int limit) override;
  absl::Status DeleteMap(const std::string& map_id) override;
  absl::Status Write(const MapWriteBatch& batch) override;
  absl::StatusOr<std::optional<std::string>> GetRecord(const std::string& map_id, RecordKind kind,
                                                       const std::string& key) override;
  absl::StatusOr<std::vector<StoredRecord>> ListRecords(const std::string& map_id, RecordKind kind,
                                                        const std::string& after_key,
                                                        int limit) override;
  absl::StatusOr<topos::v1::MapArchive> ExportMap(const std::string& map_id) override;
  absl::Status ImportMap(const std::string& map_id, const std::string& name,
                         const topos::v1::MapArchive& archive) override;
  absl::StatusOr<int64_t> CountKeys(const std::string& map_id) override;

 private:
  RocksDbMapStore() = default;

  rocksdb::ColumnFamilyHandle* FamilyOf(RecordKind kind) const;
  absl::Status CheckSchema(bool fresh);
  absl::StatusOr<std::optional<std::string>> ReadSealed(rocksdb::ColumnFamilyHandle* family,
                                                        const std::string& key,
                                                        const std::string& what,
                                                        const rocksdb::Snapshot* snapshot);
  // ALREADY_EXISTS when `map_id` is taken; otherwise batches the put of
  // `map`.
  absl::Status BatchNewMapLocked(const std::string& map_id, const topos::v1::Map& map,
                                 rocksdb::WriteBatch* batch)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(create_mutex_);
  // Writes `batch` if the disk guard lets it (`space_fraction` of the
  // reserve must be free).
  absl::Status Commit(rocksdb::WriteBatch* batch, bool sync, const std::string& what,
                      double space_fraction = 1.0);

  std::optional<DiskSpaceGuard> space_guard_;  // set by Open

  std::unique_ptr<rocksdb::DB> db_;
  std::vector<rocksdb::ColumnFamilyHandle*> handles_;  // owned; destroyed before db_
  rocksdb::ColumnFamilyHandle* maps_ = nullptr;
  rocksdb::ColumnFamilyHandle* meta_ = nullptr;
  // Serialises the check-then-write of CreateMap/ImportMap/DeleteMap so two
  // creators of one id cannot both succeed.
  absl::Mutex create_mutex_;
};

absl::StatusOr<std::unique_ptr<MapStore>> RocksDbMapStore::Open(const std::string& path,
                                                                const MapStoreOptions& options) {
  std::vector<std::string> wanted = {rocksdb::kDefaultColumnFamilyName, kMapsFamily, kMetaFamily};
  for (const KindFamily& kf : kKindFamilies) wanted.push_back(kf.family);

  const size_t live_families = wanted.size();
  std::error_code ec;
  const bool exists = std::filesystem::exists(std::filesystem::path(path) / "CURRENT", ec);
  if (!exists && !options.create_if_missing) {
    return absl::NotFoundError("the data directory holds no Topos database");
  }
  if (exists) {
    // A DB from a newer build may carry column families this build does not
    // know; RocksDB would refuse to open it without naming the cause.
    std::vector<std::string> present;
    TOPOS_RETURN_IF_ERROR(FromRocks(
        rocksdb::DB::ListColumnFamilies(rocksdb::DBOptions(), path, &present), "opening the DB"));
    for (const std::string& family : present) {
      if (std::find(std::begin(kRetiredFamilies), std::end(kRetiredFamilies), family) !=
          std::end(kRetiredFamilies)) {
        wanted.push_back(family);  // RocksDB opens every family; dropped below
        continue;
      }
      if (std::find(wanted.begin(), wanted.end(), family) == wanted.end()) {
        return absl::FailedPreconditionError(
            absl::StrCat("the DB has column family '", family, "', unknown to schema version ",
                         kSchemaVersion, "; it was written by a newer Topos"));
      }
    }
  } else {
    std::filesystem::create_directories(path, ec);
    if (ec) return absl::UnavailableError("cannot create the data directory: " + ec.message());
  }

  rocksdb::DBOptions db_options;
  db_options.create_if_missing = true;
  db_options.create_missing_column_families = true;
  db_options.paranoid_checks = true;
  db_options.keep_log_file_num = 4;
  // Each LOG line reaches the file as it is logged (RocksDB's logger loses
  // its last lines in a crash): storage/rocksdb_info_log.h.
  TOPOS_ASSIGN_OR_RETURN(db_options.info_log, OpenInfoLog(path));
  rocksdb::ColumnFamilyOptions family_options;
  if (options.write_buffer_bytes > 0) family_options.write_buffer_size = options.write_buffer_bytes;
  if (options.level0_compaction_trigger > 0) {
    family_options.level0_file_num_compaction_trigger = options.level0_compaction_trigger;
  }
  std::vector<rocksdb::ColumnFamilyDescriptor> descriptors;
  for (const std::string& family : wanted) descriptors.emplace_back(family, family_options);
  auto store = std::unique_ptr<RocksDbMapStore>(new RocksDbMapStore());
  rocksdb::DB* raw = nullptr;
  TOPOS_RETURN_IF_ERROR(FromRocks(
      rocksdb::DB::Open(db_options, path, descriptors, &store->handles_, &raw), "opening the DB"));
  store->db_.reset(raw);
  while (store->handles_.size() > live_families) {
    rocksdb::ColumnFamilyHandle* retired = store->handles_.back();
    store->handles_.pop_back();
    rocksdb::Status dropped = raw->DropColumnFamily(retired);
    raw->DestroyColumnFamilyHandle(retired).PermitUncheckedError();
    TOPOS_RETURN_IF_ERROR(FromRocks(dropped, "dropping a retired column family"));
  }
  store->space_guard_.emplace(path, options.min_free_disk_bytes);
  store->maps_ = store->handles_[1];
  store->meta_ = store->handles_[2];
  TOPOS_RETURN_IF_ERROR(store->CheckSchema(!exists));
  return std::unique_ptr<MapStore>(std::move(store));
}

RocksDbMapStore::~RocksDbMapStore() {
  if (db_ == nullptr) return;
  for (rocksdb::ColumnFamilyHandle* handle : handles_) db_->DestroyColumnFamilyHandle(handle);
  // Close() flushes nothing (the WAL already holds every write) but reports
  // errors; nothing to do with one in a destructor.
  db_->Close().PermitUncheckedError();
}

rocksdb::ColumnFamilyHandle* RocksDbMapStore::FamilyOf(RecordKind kind) const {
  for (size_t i = 0; i < std::size(kKindFamilies); ++i) {
    if (kKindFamilies[i].kind == kind) return handles_[3 + i];
  }
  return nullptr;
}

absl::Status RocksDbMapStore::CheckSchema(bool fresh) {
  std::string value;
  rocksdb::Status s = db_->Get(rocksdb::ReadOptions(), meta_, kSchemaVersionKey, &value);
  if (s.IsNotFound()) {
    if (!fresh) {
      return absl::DataLossError("the DB has no schema version record; it is not a Topos DB");
    }
    rocksdb::WriteOptions sync;
    sync.sync = true;
    return FromRocks(
        db_->Put(sync, meta_, kSchemaVersionKey, SealRecord(std::to_string(kSchemaVersion))),
        "writing the schema version");
  }
  TOPOS_RETURN_IF_ERROR(FromRocks(s, "reading the schema version"));
  TOPOS_ASSIGN_OR_RETURN(std::string_view payload, OpenRecord(value, "schema version"));
  int version = 0;
  if (!absl::SimpleAtoi(std::string(payload), &version) || version <= 0) {
    return absl::DataLossError("the stored schema version is not a positive number");
  }
  if (version > kSchemaVersion) {
    return absl::FailedPreconditionError(absl::StrCat("the DB has schema version ", version,
                                                      "; this build reads up to ", kSchemaVersion));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::optional<std::string>> RocksDbMapStore::ReadSealed(
    rocksdb::ColumnFamilyHandle* family, const std::string& key, const std::string& what,
    const rocksdb::Snapshot* snapshot) {
  rocksdb::ReadOptions read_options;
  read_options.snapshot = snapshot;
  std::string value;
  rocksdb::Status s =
      db_->Get(read_options, family, rocksdb::Slice(key.data(), key.size()), &value);
  if (s.IsNotFound()) return std::optional<std::string>();
  TOPOS_RETURN_IF_ERROR(FromRocks(s, absl::StrCat("reading ", what)));
  TOPOS_ASSIGN_OR_RETURN(std::string_view payload, OpenRecord(value, what));
  return std::optional<std::string>(std::string(payload));
}

absl::Status RocksDbMapStore::Commit(rocksdb::WriteBatch* batch, bool sync,
                                     const std::string& what, double space_fraction) {
  if (absl::Status space = space_guard_->Check(space_fraction); !space.ok()) {
    return absl::Status(space.code(), absl::StrCat(what, ": ", space.message()));
  }
  rocksdb::WriteOptions write_options;
  write_options.sync = sync;
  return FromRocks(db_->Write(write_options, batch), what);
}

absl::Status RocksDbMapStore::BatchNewMapLocked(const std::string& map_id,
                                                const topos::v1::Map& map,
                                                rocksdb::WriteBatch* batch) {
  TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> existing,
                         ReadSealed(maps_, map_id, absl::StrCat("map ", map_id), nullptr));
  if (existing.has_value()) {
    return absl::AlreadyExistsError(absl::StrCat("map '", map_id, "' already exists"));
  }
  return FromRocks(batch->Put(maps_, rocksdb::Slice(map_id.data(), map_id.size()),
                              SealRecord(map.SerializeAsString())),
                   "batching the map");
}

absl::Status RocksDbMapStore::CreateMap(const std::string& map_id, const topos::v1::Map& map,
                                        const std::string& request_id) {
  absl::MutexLock lock(&create_mutex_);
  rocksdb::WriteBatch batch;
  TOPOS_RETURN_IF_ERROR(BatchNewMapLocked(map_id, map, &batch));
  if (!request_id.empty()) {
    TOPOS_RETURN_IF_ERROR(
        FromRocks(batch.Put(meta_, absl::StrCat(kRequestPrefix, request_id), SealRecord(map_id)),
                  "batching the request id"));
    TOPOS_RETURN_IF_ERROR(
        FromRocks(batch.Put(meta_, absl::StrCat(kMapRequestPrefix, map_id), SealRecord(request_id)),
                  "batching the request id"));
  }
  return Commit(&batch, /*sync=*/true, "creating the map");
}

absl::StatusOr<std::optional<std::string>> RocksDbMapStore::FindMapByRequestId(
    const std::string& request_id) {
  return ReadSealed(meta_, absl::StrCat(kRequestPrefix, request_id), "request id record", nullptr);
}

absl::StatusOr<topos::v1::Map> RocksDbMapStore::GetMap(const std::string& map_id) {
  const std::string what = absl::StrCat("map ", map_id);
  TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> value,
                         ReadSealed(maps_, map_id, what, nullptr));
  if (!value.has_value()) return absl::NotFoundError(absl::StrCat("map '", map_id, "' not found"));
  topos::v1::Map map;
  if (!map.ParseFromString(*value)) {
    return absl::DataLossError(absl::StrCat("stored ", what, " does not parse"));
  }
  return map;
}

absl::StatusOr<std::vector<std::pair<std::string, topos::v1::Map>>> RocksDbMapStore::ListMaps(
    const std::string& after_map_id, int limit) {
  std::vector<std::pair<std::string, topos::v1::Map>> maps;
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(rocksdb::ReadOptions(), maps_));
  if (after_map_id.empty()) {
    it->SeekToFirst();
  } else {
    it->Seek(rocksdb::Slice(after_map_id.data(), after_map_id.size()));
    if (it->Valid() && it->key().ToStringView() == after_map_id) it->Next();
  }
  for (; it->Valid() && (limit <= 0 || static_cast<int>(maps.size()) < limit); it->Next()) {
    std::string id = it->key().ToString();
    const std::string what = absl::StrCat("map ", id);
    TOPOS_ASSIGN_OR_RETURN(std::string_view payload, OpenRecord(it->value().ToStringView(), what));
    topos::v1::Map map;
    if (!map.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      return absl::DataLossError(absl::StrCat("stored ", what, " does not parse"));
    }
    maps.emplace_back(std::move(id), std::move(map));
  }
  TOPOS_RETURN_IF_ERROR(FromRocks(it->status(), "listing maps"));
  return maps;
}

absl::Status RocksDbMapStore::DeleteMap(const std::string& map_id) {
  absl::MutexLock lock(&create_mutex_);
  TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> existing,
                         ReadSealed(maps_, map_id, absl::StrCat("map ", map_id), nullptr));
  if (!existing.has_value()) {
    return absl::NotFoundError(absl::StrCat("map '", map_id, "' not found"));
  }
  rocksdb::WriteBatch batch;
  const std::string begin = MapPrefix(map_id);
  const std::string end = MapPrefixEnd(map_id);
  for (size_t i = 0; i < std::size(kKindFamilies); ++i) {
    TOPOS_RETURN_IF_ERROR(FromRocks(batch.DeleteRange(handles_[3 + i], begin, end), "batching"));
  }
  TOPOS_RETURN_IF_ERROR(
      FromRocks(batch.Delete(maps_, rocksdb::Slice(map_id.data(), map_id.size())), "batching"));
  TOPOS_ASSIGN_OR_RETURN(
      std::optional<std::string> request_id,
      ReadSealed(meta_, absl::StrCat(kMapRequestPrefix, map_id), "request id record", nullptr));
  if (request_id.has_value()) {
    TOPOS_RETURN_IF_ERROR(
        FromRocks(batch.Delete(meta_, absl::StrCat(kRequestPrefix, *request_id)), "batching"));
    TOPOS_RETURN_IF_ERROR(
        FromRocks(batch.Delete(meta_, absl::StrCat(kMapRequestPrefix, map_id)), "batching"));
  }
  // Half the reserve: deleting a map is how an operator frees space.
  return Commit(&batch, /*sync=*/true, "deleting the map", /*space_fraction=*/0.5);
}

absl::Status RocksDbMapStore::Write(const MapWriteBatch& batch) {
  rocksdb::WriteBatch rocks_batch;
  const std::string prefix = MapPrefix(batch.map_id);
  for (const RecordWrite& write : batch.writes) {
    rocksdb::ColumnFamilyHandle* family = FamilyOf(write.kind);
    if (family == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("record write has unsupported kind ", static_cast<int>(write.kind)));
    }
    if (write.key.empty()) return absl::InvalidArgumentError("record write has an empty key");
    const std::string key = prefix + write.key;
    if (write.value.has_value()) {
      TOPOS_RETURN_IF_ERROR(
          FromRocks(rocks_batch.Put(family, key, SealRecord(*write.value)), "batching"));
    } else {
      TOPOS_RETURN_IF_ERROR(FromRocks(rocks_batch.Delete(family, key), "batching"));
    }
  }
  // The existence check and the write are not atomic with DeleteMap; the
  // server never deletes a map with live writers (DeleteMap refuses while
  // sessions are active), so a batch cannot resurrect a deleted map's keys.
  TOPOS_ASSIGN_OR_RETURN(
      std::optional<std::string> existing,
      ReadSealed(maps_, batch.map_id, absl::StrCat("map ", batch.map_id), nullptr));
  if (!existing.has_value()) {
    return absl::NotFoundError(absl::StrCat("map '", batch.map_id, "' not found"));
  }
  if (batch.map.has_value()) {
    TOPOS_RETURN_IF_ERROR(
        FromRocks(rocks_batch.Put(maps_, batch.map_id, SealRecord(batch.map->SerializeAsString())),
                  "batching"));
  }
  return Commit(&rocks_batch, batch.sync, "writing map records");
}

absl::StatusOr<std::optional<std::string>> RocksDbMapStore::GetRecord(const std::string& map_id,
                                                                      RecordKind kind,
                                                                      const std::string& key) {
  rocksdb::ColumnFamilyHandle* family = FamilyOf(kind);
  if (family == nullptr) return absl::InvalidArgumentError("unsupported record kind");
  return ReadSealed(
      family, MapPrefix(map_id) + std::string(key),
      absl::StrCat(topos::v1::RecordKind_Name(kind), " record '", key, "' of map ", map_id),
      nullptr);
}

absl::StatusOr<std::vector<StoredRecord>> RocksDbMapStore::ListRecords(const std::string& map_id,
                                                                       RecordKind kind,
                                                                       const std::string& after_key,
                                                                       int limit) {
  rocksdb::ColumnFamilyHandle* family = FamilyOf(kind);
  if (family == nullptr) return absl::InvalidArgumentError("unsupported record kind");
  const std::string prefix = MapPrefix(map_id);
  const std::string end = MapPrefixEnd(map_id);
  rocksdb::Slice upper(end);
  rocksdb::ReadOptions read_options;
  read_options.iterate_upper_bound = &upper;
  std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(read_options, family));
  const std::string start = prefix + std::string(after_key);
  it->Seek(start);
  if (!after_key.empty() && it->Valid() && it->key().ToStringView() == start) it->Next();
  std::vector<StoredRecord> records;
  for (; it->Valid() && (limit <= 0 || static_cast<int>(records.size()) < limit); it->Next()) {
    StoredRecord record;
    record.key = std::string(it->key().ToStringView().substr(prefix.size()));
    TOPOS_ASSIGN_OR_RETURN(std::string_view payload,
                           OpenRecord(it->value().ToStringView(),
                                      absl::StrCat(topos::v1::RecordKind_Name(kind), " record '",
                                                   record.key, "' of map ", map_id)));
    record.value = std::string(payload);
    records.push_back(std::move(record));
  }
  TOPOS_RETURN_IF_ERROR(FromRocks(it->status(), "listing records"));
  return records;
}

absl::StatusOr<topos::v1::MapArchive> RocksDbMapStore::ExportMap(const std::string& map_id) {
  const rocksdb::Snapshot* snapshot = db_->GetSnapshot();
  struct Release {
    rocksdb::DB* db;
    const rocksdb::Snapshot* snapshot;
    ~Release() { db->ReleaseSnapshot(snapshot); }
  } release{db_.get(), snapshot};

  topos::v1::MapArchive archive;
  TOPOS_ASSIGN_OR_RETURN(std::optional<std::string> map_value,
                         ReadSealed(maps_, map_id, absl::StrCat("map ", map_id), snapshot));
  if (!map_value.has_value()) {
    return absl::NotFoundError(absl::StrCat("map '", map_id, "' not found"));
  }
  if (!archive.mutable_map()->ParseFromString(*map_value)) {
    return absl::DataLossError(absl::StrCat("stored map ", map_id, " does not parse"));
  }
  const std::string prefix = MapPrefix(map_id);
  const std::string end = MapPrefixEnd(map_id);
  rocksdb::Slice upper(end);
  rocksdb::ReadOptions read_options;
  read_options.snapshot = snapshot;
  read_options.iterate_upper_bound = &upper;
  for (size_t i = 0; i < std::size(kKindFamilies); ++i) {
    std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(read_options, handles_[3 + i]));
    for (it->Seek(prefix); it->Valid(); it->Next()) {
      topos::v1::MapRecord* record = archive.add_records();
      record->set_kind(kKindFamilies[i].kind);
      record->set_key(std::string(it->key().ToStringView().substr(prefix.size())));
      TOPOS_ASSIGN_OR_RETURN(
          std::string_view payload,
          OpenRecord(it->value().ToStringView(),
                     absl::StrCat(kKindFamilies[i].family, " record of map ", map_id)));
      record->set_value(std::string(payload));
    }
    TOPOS_RETURN_IF_ERROR(FromRocks(it->status(), "exporting the map"));
  }
  return archive;
}

absl::Status RocksDbMapStore::ImportMap(const std::string& map_id, const std::string& name,
                                        const topos::v1::MapArchive& archive) {
  absl::MutexLock lock(&create_mutex_);
  topos::v1::Map map = archive.map();
  map.set_name(name);
  rocksdb::WriteBatch batch;
  TOPOS_RETURN_IF_ERROR(BatchNewMapLocked(map_id, map, &batch));
  const std::string prefix = MapPrefix(map_id);
  for (int i = 0; i < archive.records_size(); ++i) {
    const topos::v1::MapRecord& record = archive.records(i);
    rocksdb::ColumnFamilyHandle* family = FamilyOf(record.kind());
    if (family == nullptr || record.key().empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("archive record ", i, " has an unsupported kind or an empty key"));
    }
    TOPOS_RETURN_IF_ERROR(FromRocks(
        batch.Put(family, prefix + record.key(), SealRecord(record.value())), "batching"));
  }
  return Commit(&batch, /*sync=*/true, "importing the map");
}

absl::StatusOr<int64_t> RocksDbMapStore::CountKeys(const std::string& map_id) {
  int64_t count = 0;
  std::string value;
  rocksdb::Status s =
      db_->Get(rocksdb::ReadOptions(), maps_, rocksdb::Slice(map_id.data(), map_id.size()), &value);
  if (s.ok()) ++count;
  const std::string prefix = MapPrefix(map_id);
  const std::string end = MapPrefixEnd(map_id);
  rocksdb::Slice upper(end);
  rocksdb::ReadOptions read_options;
  read_options.iterate_upper_bound = &upper;
  for (size_t i = 0; i < std::size(kKindFamilies); ++i) {
    std::unique_ptr<rocksdb::Iterator> it(db_->NewIterator(read_options, handles_[3 + i]));
    for (it->Seek(prefix); it->Valid(); it->Next()) ++count;
    TOPOS_RETURN_IF_ERROR(FromRocks(it->status(), "counting keys"));
  }
  return count;
}

}  // namespace

absl::StatusOr<std::unique_ptr<MapStore>> MapStore::Open(const std::string& path,
                                                         const MapStoreOptions& options) {
  return RocksDbMapStore::Open(path, options);
}

}  // namespace topos::storage
