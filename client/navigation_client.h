// NavigationClient: a robot's connection to a Topos server — map set-up and
// one Navigate session that survives dropped connections.
//
// A session sends frames in order and delivers every NavigateEvent to a
// callback. When the stream breaks (server restart, network drop) Send()
// reconnects with the session's resume token and re-sends the frames the
// server had not acknowledged, so nothing is lost or counted twice.
//
// Thread-safety: NavigationClient's unary methods are thread-safe.
// A NavigationSession is used by one thread (the one that calls Send and
// Finish); its event callback runs on an internal reader thread.
#ifndef TOPOS_CLIENT_NAVIGATION_CLIENT_H_
#define TOPOS_CLIENT_NAVIGATION_CLIENT_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "topos/v1/map.pb.h"
#include "topos/v1/navigate.pb.h"

namespace topos::client {

struct ClientOptions {
  // Deadline of each unary call.
  std::chrono::milliseconds rpc_timeout{10000};
  // How long a session keeps trying to reconnect before Send fails.
  std::chrono::milliseconds reconnect_budget{30000};
  // Frames kept for re-sending until acknowledged; Send blocks (waits for
  // acknowledgements) when this many are unacknowledged.
  int max_unacknowledged_frames = 256;
};

class NavigationSession;

class NavigationClient {
 public:
  // Connects (lazily) to `target`, e.g. "127.0.0.1:50051". Plaintext.
  static absl::StatusOr<std::unique_ptr<NavigationClient>> Create(const std::string& target,
                                                                  ClientOptions options = {});
  ~NavigationClient();

  // GetMap, and CreateMap with `config` when it does not exist.
  absl::StatusOr<v1::Map> GetOrCreateMap(const std::string& map_id, const v1::MapConfig& config);

  using EventCallback = std::function<void(const v1::NavigateEvent&)>;
  // Opens a Navigate session for `robot_id` on `maps/{map_id}`.
  absl::StatusOr<std::unique_ptr<NavigationSession>> OpenSession(const std::string& map_id,
                                                                 const std::string& robot_id,
                                                                 EventCallback on_event);

 private:
  struct Impl;
  explicit NavigationClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  friend class NavigationSession;
};

class NavigationSession {
 public:
  ~NavigationSession();

  // Sends one frame (its sequence_number must grow by at least 1 each call).
  // Blocks while the server applies back-pressure or too many frames are
  // unacknowledged. Reconnects and re-sends transparently on a dropped
  // stream; fails only when the server rejects the session or the
  // reconnect budget runs out.
  absl::Status Send(const v1::Frame& frame);

  // Half-closes, waits until the server has processed and acknowledged
  // everything (or the stream ends), and returns the stream's status.
  absl::Status Finish();

  // The server's resume token (empty before the session opened).
  std::string resume_token() const;
  // Highest sequence number the server acknowledged as durable.
  uint64_t last_acknowledged() const;
  // Number of times the session reconnected.
  int reconnects() const;

 private:
  struct State;
  explicit NavigationSession(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
  friend class NavigationClient;
};

}  // namespace topos::client

#endif  // TOPOS_CLIENT_NAVIGATION_CLIENT_H_
