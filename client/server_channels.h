// ServerChannels: the gRPC channels to a list of Topos server addresses, in
// order of preference, with failover.
//
// One channel per address, created lazily by gRPC, with the keepalive and
// reconnect back-off of ClientOptions. `Connect` returns the first address,
// starting from the one that last worked, whose channel connects within
// connect_timeout; an address that fails is skipped until the others have
// been tried too. Every address serves the same maps (replicas behind a
// shared store, or one server reached over two links); a resume token is
// only understood by a server that shares the session's store.
//
// Thread-safety: thread-safe.
#ifndef TOPOS_CLIENT_SERVER_CHANNELS_H_
#define TOPOS_CLIENT_SERVER_CHANNELS_H_

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "client/client_options.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::client {

class ServerChannels {
 public:
  struct Endpoint {
    std::string target;
    std::shared_ptr<grpc::Channel> channel;
    std::unique_ptr<v1::Topos::Stub> topos;
    std::unique_ptr<grpc::health::v1::Health::Stub> health;
  };

  // INVALID_ARGUMENT for an empty list, an empty address or inconsistent
  // security options; NOT_FOUND for an unreadable certificate, key or token
  // file (client/channel_security.h).
  static absl::StatusOr<std::unique_ptr<ServerChannels>> Create(
      const std::vector<std::string>& targets, const ClientOptions& options);

  // The first endpoint that connects, trying each address once from the
  // preferred one, each for at most connect_timeout and never past
  // `give_up`. UNAVAILABLE naming every address when none connects.
  // Endpoints live as long as this object.
  absl::StatusOr<Endpoint*> Connect(std::chrono::system_clock::time_point give_up);

  // The address after `failed` becomes the preferred one (a call on it
  // failed in a way another server may not).
  void MarkFailed(const Endpoint* failed);

  // A context with the options' metadata, `deadline` (none when
  // time_point::max()) and the map routing header of `name` (a map id, a
  // map name or a name under a map: client/map_routing.h; "" for calls
  // that name no map).
  std::unique_ptr<grpc::ClientContext> NewContext(std::chrono::system_clock::time_point deadline,
                                                  const std::string& name) const;

  const ClientOptions& options() const { return options_; }
  // "a, b, c", for messages.
  std::string Describe() const;

 private:
  ServerChannels(std::vector<std::unique_ptr<Endpoint>> endpoints, const ClientOptions& options)
      : endpoints_(std::move(endpoints)), options_(options) {}

  const std::vector<std::unique_ptr<Endpoint>> endpoints_;
  const ClientOptions options_;
  mutable absl::Mutex mutex_;
  size_t preferred_ ABSL_GUARDED_BY(mutex_) = 0;
};

// Codes after which another attempt (a reconnect, the next address) may
// succeed; everything else is the server's answer.
bool IsRetryable(grpc::StatusCode code);

absl::Status ToAbsl(const grpc::Status& status);

}  // namespace topos::client

#endif  // TOPOS_CLIENT_SERVER_CHANNELS_H_
