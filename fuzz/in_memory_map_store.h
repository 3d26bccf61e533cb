// InMemoryMapStore: a storage::MapStore in a std::map, for fuzz targets that
// feed hostile records to the server's loaders at libFuzzer speed (the
// RocksDB store fsyncs every batch). Values are kept as given: the record
// envelope has its own target (record_envelope_fuzzer), so what reaches the
// decoders here is exactly the fuzzer's bytes.
//
// Not thread-safe (a fuzz target runs one input at a time).
#ifndef TOPOS_FUZZ_IN_MEMORY_MAP_STORE_H_
#define TOPOS_FUZZ_IN_MEMORY_MAP_STORE_H_

#include <map>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "storage/map_store.h"

namespace topos::fuzzing {

class InMemoryMapStore final : public storage::MapStore {
 public:
  absl::Status CreateMap(const std::string& map_id, const topos::v1::Map& map,
                         const std::string&) override {
    if (!maps_.emplace(map_id, map).second) return absl::AlreadyExistsError(map_id);
    return absl::OkStatus();
  }
  absl::StatusOr<std::optional<std::string>> FindMapByRequestId(const std::string&) override {
    return std::optional<std::string>();
  }
  absl::StatusOr<topos::v1::Map> GetMap(const std::string& map_id) override {
    auto it = maps_.find(map_id);
    if (it == maps_.end()) return absl::NotFoundError(map_id);
    return it->second;
  }
  absl::StatusOr<std::vector<std::pair<std::string, topos::v1::Map>>> ListMaps(
      const std::string& after, int limit) override {
    std::vector<std::pair<std::string, topos::v1::Map>> out;
    for (auto it = maps_.upper_bound(after);
         it != maps_.end() && (limit <= 0 || static_cast<int>(out.size()) < limit); ++it) {
      out.emplace_back(it->first, it->second);
    }
    return out;
  }
  absl::Status DeleteMap(const std::string& map_id) override {
    if (maps_.erase(map_id) == 0) return absl::NotFoundError(map_id);
    for (auto it = records_.begin(); it != records_.end();) {
      it = std::get<0>(it->first) == map_id ? records_.erase(it) : std::next(it);
    }
    return absl::OkStatus();
  }
  absl::Status Write(const storage::MapWriteBatch& batch) override {
    if (!maps_.contains(batch.map_id)) return absl::NotFoundError(batch.map_id);
    for (const storage::RecordWrite& write : batch.writes) {
      if (write.kind == topos::v1::RECORD_KIND_UNSPECIFIED || write.key.empty()) {
        return absl::InvalidArgumentError("record kind or key");
      }
    }
    if (batch.map.has_value()) maps_[batch.map_id] = *batch.map;
    for (const storage::RecordWrite& write : batch.writes) {
      const Key key{batch.map_id, write.kind, write.key};
      if (write.value.has_value()) {
        records_[key] = *write.value;
      } else {
        records_.erase(key);
      }
    }
    return absl::OkStatus();
  }
  absl::StatusOr<std::optional<std::string>> GetRecord(const std::string& map_id,
                                                       topos::v1::RecordKind kind,
                                                       const std::string& key) override {
    auto it = records_.find(Key{map_id, kind, key});
    if (it == records_.end()) return std::optional<std::string>();
    return std::optional<std::string>(it->second);
  }
  absl::StatusOr<std::vector<storage::StoredRecord>> ListRecords(const std::string& map_id,
                                                                 topos::v1::RecordKind kind,
                                                                 const std::string& after_key,
                                                                 int limit) override {
    std::vector<storage::StoredRecord> out;
    for (auto it = records_.upper_bound(Key{map_id, kind, after_key});
         it != records_.end() && std::get<0>(it->first) == map_id &&
         std::get<1>(it->first) == kind && (limit <= 0 || static_cast<int>(out.size()) < limit);
         ++it) {
      out.push_back(storage::StoredRecord{std::get<2>(it->first), it->second});
    }
    return out;
  }
  absl::StatusOr<topos::v1::MapArchive> ExportMap(const std::string& map_id) override {
    topos::v1::MapArchive archive;
    *archive.mutable_map() = maps_.at(map_id);
    for (const auto& [key, value] : records_) {
      if (std::get<0>(key) != map_id) continue;
      auto* record = archive.add_records();
      record->set_kind(std::get<1>(key));
      record->set_key(std::get<2>(key));
      record->set_value(value);
    }
    return archive;
  }
  absl::Status ImportMap(const std::string& map_id, const std::string& name,
                         const topos::v1::MapArchive& archive) override {
    topos::v1::Map map = archive.map();
    map.set_name(name);
    if (maps_.contains(map_id)) return absl::AlreadyExistsError(map_id);
    storage::MapWriteBatch batch;
    batch.map_id = map_id;
    for (const auto& record : archive.records()) {
      batch.writes.push_back(storage::RecordWrite{record.kind(), record.key(), record.value()});
    }
    maps_.emplace(map_id, map);
    absl::Status written = Write(batch);
    if (!written.ok()) maps_.erase(map_id);
    return written;
  }
  absl::StatusOr<int64_t> CountKeys(const std::string& map_id) override {
    int64_t count = maps_.contains(map_id) ? 1 : 0;
    for (const auto& [key, value] : records_) count += std::get<0>(key) == map_id;
    return count;
  }

 private:
  using Key = std::tuple<std::string, topos::v1::RecordKind, std::string>;
  std::map<std::string, topos::v1::Map> maps_;
  std::map<Key, std::string> records_;
};

}  // namespace topos::fuzzing

#endif  // TOPOS_FUZZ_IN_MEMORY_MAP_STORE_H_
