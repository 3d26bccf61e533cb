// MapRegistry: the server's maps — creates and deletes them in the store and
// keeps one live MapRuntime per map, loaded on first use.
//
// Ownership: borrows the store and metrics (they outlive it); hands out
// shared_ptr<MapRuntime> so a stream keeps its runtime alive even if the
// registry drops it. Thread-safe. Loading may read the whole map: call from
// worker threads, never from gRPC reactor callbacks.
#ifndef TOPOS_SERVER_MAP_REGISTRY_H_
#define TOPOS_SERVER_MAP_REGISTRY_H_

#include <map>
#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "server/map_runtime.h"
#include "server/metrics.h"
#include "server/resource_names.h"
#include "storage/map_store.h"
#include "topos/v1/map.pb.h"

namespace topos::server {

class MapRegistry {
 public:
  MapRegistry(storage::MapStore* store, ServerMetrics* metrics)
      : store_(store), metrics_(metrics) {}

  storage::MapStore& store() const { return *store_; }

  // Validates and stores a new map (see CreateMapRequest): resolves the
  // config, computes the fingerprint, remembers request_id. A retried
  // request_id returns the map it created. INVALID_ARGUMENT naming the
  // field; ALREADY_EXISTS, or FAILED_PRECONDITION when the map exists and
  // takes no writes (moving or read-only).
  absl::StatusOr<topos::v1::Map> Create(const std::string& map_id, const topos::v1::Map& map,
                                        const std::string& request_id);

  // The live runtime of `map_id`, loading it if needed. NOT_FOUND,
  // DATA_LOSS, FAILED_PRECONDITION (fingerprint mismatch).
  absl::StatusOr<std::shared_ptr<MapRuntime>> Get(const std::string& map_id);

  // Deletes the map and its records, and ends its watchers (NOT_FOUND
  // naming the map). FAILED_PRECONDITION while a session is attached to it
  // or while it is moving (server/map_state.h); NOT_FOUND.
  absl::Status Delete(const std::string& map_id);

  // Makes the map active, moving or read-only (MapWriter::SetState) and
  // returns it. NOT_FOUND; INVALID_ARGUMENT naming `state` or `reason`;
  // FAILED_PRECONDITION for a second move.
  absl::StatusOr<topos::v1::Map> SetState(const std::string& map_id, topos::v1::MapState state,
                                          const std::string& reason);

  // Ends the watchers of every loaded map with `why` (server drain).
  void EndAllWatchers(const absl::Status& why);

  // Forgets a cached runtime (after an import failed to load, for instance).
  void Evict(const std::string& map_id);

 private:
  storage::MapStore* const store_;
  ServerMetrics* const metrics_;
  // Serialises loads and deletes so two first users of a map load it once
  // and a delete never races a load. Taken before mutex_, never after it.
  absl::Mutex load_mutex_ ABSL_ACQUIRED_BEFORE(mutex_);
  absl::Mutex mutex_;
  std::map<std::string, std::shared_ptr<MapRuntime>> runtimes_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_MAP_REGISTRY_H_
