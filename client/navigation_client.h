// NavigationClient: a robot's (or an operator's) connection to Topos — the
// map API by hand (maps, places, recognition, watching, export/import,
// health) and Navigate sessions that survive dropped connections
// (client/navigate_stream.h).
//
// Every call goes to the first server address of the list that connects
// (client/server_channels.h) and carries ClientOptions' deadline and
// metadata. Unary calls that fail with UNAVAILABLE on one address are tried
// on the next; other errors are the server's answer and are returned as
// they are (NOT_FOUND for an unknown map, ...). UNAVAILABLE naming the
// addresses when no server is reachable.
//
// Thread-safety: thread-safe. Sessions and watches may outlive nothing:
// destroy them before the client.
#ifndef TOPOS_CLIENT_NAVIGATION_CLIENT_H_
#define TOPOS_CLIENT_NAVIGATION_CLIENT_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/client_options.h"
#include "client/navigate_stream.h"
#include "topos/v1/map.pb.h"
#include "topos/v1/navigate.pb.h"
#include "topos/v1/place.pb.h"
#include "topos/v1/topos_service.pb.h"

namespace topos::client {

class ServerChannels;
class MapWatch;

class NavigationClient {
 public:
  // Connects (lazily) to `target`, e.g. "127.0.0.1:50051"; plaintext unless
  // options.security names a CA (TLS) and/or a token.
  static absl::StatusOr<std::unique_ptr<NavigationClient>> Create(const std::string& target,
                                                                  ClientOptions options = {});
  // The same with addresses to fail over to, in order of preference.
  static absl::StatusOr<std::unique_ptr<NavigationClient>> Create(
      const std::vector<std::string>& targets, ClientOptions options = {});
  ~NavigationClient();

  // ---- Maps (ids without the "maps/" prefix) ----
  absl::StatusOr<v1::Map> GetMap(const std::string& map_id);
  // `request_id` empty: a fresh one, so a retried call cannot create twice.
  absl::StatusOr<v1::Map> CreateMap(const std::string& map_id, const v1::Map& map,
                                    const std::string& request_id = "");
  // GetMap, and CreateMap with `config` when it does not exist.
  absl::StatusOr<v1::Map> GetOrCreateMap(const std::string& map_id, const v1::MapConfig& config);
  // Every map, all pages.
  absl::StatusOr<std::vector<v1::Map>> ListMaps();
  absl::Status DeleteMap(const std::string& map_id);
  // Makes the map active, moving or read-only on the server (SetMapState,
  // admin only); returns the map as it now is.
  absl::StatusOr<v1::Map> SetMapState(const std::string& map_id, v1::MapState state,
                                      const std::string& reason);

  // ---- Places ----
  // Every place of the map, all pages.
  absl::StatusOr<std::vector<v1::Place>> ListPlaces(const std::string& map_id, v1::PlaceView view);
  // `place_id` is the decimal id (the last part of the place's name).
  absl::StatusOr<v1::Place> GetPlace(const std::string& map_id, const std::string& place_id,
                                     v1::PlaceView view);
  absl::StatusOr<v1::RecognizeResponse> Recognize(const std::string& map_id,
                                                  const std::vector<v1::Frame>& frames);

  // ---- Streams ----
  using EventCallback = NavigateStream::EventCallback;
  // Opens a Navigate session for `robot_id` on `maps/{map_id}`.
  absl::StatusOr<std::unique_ptr<NavigateStream>> OpenSession(const std::string& map_id,
                                                              const std::string& robot_id,
                                                              EventCallback on_event);
  // Starts watching the map's place events (WatchMap): `on_event` runs on
  // the watch's thread for each. Returns once the watch is registered on
  // the server (events from then on are delivered) or the call has ended
  // (an unknown map: MapWatch::Wait returns NOT_FOUND).
  absl::StatusOr<std::unique_ptr<MapWatch>> Watch(const std::string& map_id,
                                                  bool include_frame_results,
                                                  EventCallback on_event);

  // ExportMap: `on_chunk` gets every chunk in order (header, data...,
  // trailer); its error stops the export and is returned.
  absl::Status ExportMap(const std::string& map_id,
                         const std::function<absl::Status(const v1::MapArchiveChunk&)>& on_chunk);
  // ImportMap into the new map `map_id`: `next_chunk` returns the chunks of
  // an export in order, then OUT_OF_RANGE at the end (another error stops
  // the import and is returned).
  absl::StatusOr<v1::Map> ImportMap(
      const std::string& map_id,
      const std::function<absl::StatusOr<v1::MapArchiveChunk>()>& next_chunk);

  // grpc.health.v1 Check of `service` ("" = the whole server): true when
  // SERVING, false when NOT_SERVING (draining, storage read-only);
  // UNAVAILABLE when unreachable, NOT_FOUND for an unknown service.
  absl::StatusOr<bool> Health(const std::string& service = "");

  const ClientOptions& options() const;
  // The server addresses, "a, b".
  std::string targets() const;

 private:
  explicit NavigationClient(std::unique_ptr<ServerChannels> channels);
  std::unique_ptr<ServerChannels> channels_;
};

// A running WatchMap. Thread-safety: thread-safe.
class MapWatch {
 public:
  virtual ~MapWatch() = default;
  // Ends the watch (the server sees a cancel); Wait then returns CANCELLED.
  virtual void Cancel() = 0;
  // Blocks until the watch ends: NOT_FOUND when the map was deleted,
  // UNAVAILABLE when the server went away, CANCELLED after Cancel.
  virtual absl::Status Wait() = 0;
  // Wait for at most `timeout`: true (and `*status` set) when it ended.
  virtual bool WaitFor(std::chrono::milliseconds timeout, absl::Status* status) = 0;
};

}  // namespace topos::client

#endif  // TOPOS_CLIENT_NAVIGATION_CLIENT_H_
