// ClientOptions: how a robot's client talks to Topos servers — deadlines,
// keepalive and reconnection suited to a robot on Wi-Fi, the acknowledgement
// window of a Navigate session, and metadata sent with every call.
//
// The defaults assume a link that drops for seconds at a time (a robot
// driving between access points): a dead connection is noticed within
// keepalive_time + keepalive_timeout (20 s) even when no frame is in flight,
// a stream whose server stops answering is abandoned after stall_timeout,
// and reconnection is retried every 0.1..2 s (gRPC's own default backs off
// to 2 minutes) for reconnect_budget before the caller hears of it.
//
// Thread-safety: a plain value.
#ifndef TOPOS_CLIENT_CLIENT_OPTIONS_H_
#define TOPOS_CLIENT_CLIENT_OPTIONS_H_

#include <chrono>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "client/channel_security.h"

namespace topos::client {

struct ClientOptions {
  // Deadline of each unary call, per server address tried.
  std::chrono::milliseconds rpc_timeout{10000};
  // Deadline of ExportMap and ImportMap (they move a whole map).
  std::chrono::milliseconds transfer_timeout{600000};
  // How long to wait for a connection to one address before the next one of
  // the list is tried.
  std::chrono::milliseconds connect_timeout{3000};
  // How long a session keeps trying to reconnect (over every address)
  // before Send fails with UNAVAILABLE.
  std::chrono::milliseconds reconnect_budget{30000};
  // Back-off between reconnection rounds: doubles from the first value up
  // to the second. Also the channel's own reconnect back-off.
  std::chrono::milliseconds initial_backoff{100};
  std::chrono::milliseconds max_backoff{2000};
  // HTTP/2 keepalive: a ping after keepalive_time without traffic, the
  // connection is dead when no answer comes within keepalive_timeout. The
  // server accepts pings 10 s apart or more (server/topos_server.cc).
  std::chrono::milliseconds keepalive_time{15000};
  std::chrono::milliseconds keepalive_timeout{5000};
  // A session whose frames wait for an acknowledgement with no event at all
  // from the server for this long reconnects (a proxy may keep answering
  // keepalive pings for a server that is gone).
  std::chrono::milliseconds stall_timeout{30000};
  // Frames kept for re-sending until acknowledged; Send waits when this
  // many are unacknowledged. Sent to the server in OpenSession, which then
  // acknowledges at least every half window.
  int max_unacknowledged_frames = 256;
  // Metadata added to every call (routing headers, tracing).
  std::vector<std::pair<std::string, std::string>> metadata;
  // TLS (server CA, client certificate) and the bearer token of every
  // channel; the default is plaintext without a token (loopback).
  ChannelSecurity security;

  // INVALID_ARGUMENT naming the first bad field.
  absl::Status Validate() const;
};

}  // namespace topos::client

#endif  // TOPOS_CLIENT_CLIENT_OPTIONS_H_
