// MapStore: the durable home of maps and everything they own (places,
// subplaces, the place tree and models, robot sessions, the event log).
//
// Records are opaque bytes to the store, grouped by map and RecordKind; the
// server decides their schema. Every value is sealed with a checksum
// (storage/record_envelope.h), so corruption reads back as DATA_LOSS.
//
// The RocksDB implementation keeps one DB per data directory with one column
// family per kind, keys `{map_id}/{key}`; a map id never contains '/'.
//
// Thread-safety: every method is safe to call concurrently. Write() batches
// are atomic, but the store does not order writers of the same map: the
// server serialises updates of one map (single writer per map).
#ifndef TOPOS_STORAGE_MAP_STORE_H_
#define TOPOS_STORAGE_MAP_STORE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "topos/v1/map.pb.h"
#include "topos/v1/map_archive.pb.h"

namespace topos::storage {

// The schema version this build writes. Opening a DB with a newer version is
// FAILED_PRECONDITION.
inline constexpr int kSchemaVersion = 1;

struct MapStoreOptions {
  // Create the directory and DB when absent.
  bool create_if_missing = true;
  // Refuse writes (RESOURCE_EXHAUSTED, nothing written) while the
  // filesystem has fewer bytes free (storage/disk_space_guard.h); DeleteMap
  // needs half. 0 = no reserve.
  uint64_t min_free_disk_bytes = 0;
  // RocksDB's write_buffer_size and level0_file_num_compaction_trigger for
  // every column family; 0 = RocksDB's default (64 MiB, 4). See
  // ServerConfig.rocksdb_write_buffer_bytes.
  uint64_t write_buffer_bytes = 0;
  int level0_compaction_trigger = 0;
};

// One put or delete of a record inside a WriteBatch.
struct RecordWrite {
  topos::v1::RecordKind kind = topos::v1::RECORD_KIND_UNSPECIFIED;
  std::string key;
  // The value to store; nullopt deletes the record.
  std::optional<std::string> value;
};

// An atomic update of one map: optionally its Map resource, plus records.
struct MapWriteBatch {
  std::string map_id;
  // When set, replaces the stored Map (e.g. new place_count).
  std::optional<topos::v1::Map> map;
  std::vector<RecordWrite> writes;
  // fsync the WAL before returning. Learned places and acknowledged session
  // state use true; a process crash never loses a false write that returned,
  // a power cut might.
  bool sync = true;
};

// One stored record, as returned by scans.
struct StoredRecord {
  std::string key;
  std::string value;
};

class MapStore {
 public:
  // Opens (or creates) the RocksDB store in `path`.
  // Errors: FAILED_PRECONDITION for a DB written by a newer schema or with
  // unknown column families, or one already open by another process;
  // DATA_LOSS for a corrupt DB or schema record; UNAVAILABLE for I/O errors.
  static absl::StatusOr<std::unique_ptr<MapStore>> Open(const std::string& path,
                                                        const MapStoreOptions& options);

  virtual ~MapStore() = default;
  MapStore(const MapStore&) = delete;
  MapStore& operator=(const MapStore&) = delete;

  // Stores a new map under `map_id` (map.name is stored as given).
  // A non-empty `request_id` is remembered, see FindMapByRequestId.
  // ALREADY_EXISTS when the id is taken.
  virtual absl::Status CreateMap(const std::string& map_id, const topos::v1::Map& map,
                                 const std::string& request_id) = 0;

  // The map id an earlier CreateMap with this request id created, if any.
  virtual absl::StatusOr<std::optional<std::string>> FindMapByRequestId(
      const std::string& request_id) = 0;

  // NOT_FOUND, DATA_LOSS.
  virtual absl::StatusOr<topos::v1::Map> GetMap(const std::string& map_id) = 0;

  // Up to `limit` maps whose id sorts after `after_map_id` (empty = from the
  // start), in id order, as (id, map) pairs.
  virtual absl::StatusOr<std::vector<std::pair<std::string, topos::v1::Map>>> ListMaps(
      const std::string& after_map_id, int limit) = 0;

  // Removes the map and every record it owns, in one synced batch.
  // NOT_FOUND when absent.
  virtual absl::Status DeleteMap(const std::string& map_id) = 0;

  // Applies `batch` atomically. NOT_FOUND if the map does not exist;
  // INVALID_ARGUMENT for an unspecified kind or empty key.
  virtual absl::Status Write(const MapWriteBatch& batch) = 0;

  // One record's value; nullopt when absent. DATA_LOSS when corrupt.
  virtual absl::StatusOr<std::optional<std::string>> GetRecord(const std::string& map_id,
                                                               topos::v1::RecordKind kind,
                                                               const std::string& key) = 0;

  // Up to `limit` records of a kind whose key sorts after `after_key`
  // (empty = from the start), in key order, read from one snapshot.
  // limit <= 0 means all. DATA_LOSS if any is corrupt.
  virtual absl::StatusOr<std::vector<StoredRecord>> ListRecords(const std::string& map_id,
                                                                topos::v1::RecordKind kind,
                                                                const std::string& after_key,
                                                                int limit) = 0;

  // Every record of the map, all kinds, from one snapshot (for ExportMap).
  virtual absl::StatusOr<topos::v1::MapArchive> ExportMap(const std::string& map_id) = 0;

  // Creates map `map_id` from an archive in one synced batch (archive.map's
  // name is replaced by `name`). ALREADY_EXISTS when taken.
  virtual absl::Status ImportMap(const std::string& map_id, const std::string& name,
                                 const topos::v1::MapArchive& archive) = 0;

  // The number of stored keys (all kinds, including the map itself) that
  // belong to `map_id`; for tests and operators.
  virtual absl::StatusOr<int64_t> CountKeys(const std::string& map_id) = 0;

 protected:
  MapStore() = default;
};

}  // namespace topos::storage

#endif  // TOPOS_STORAGE_MAP_STORE_H_
