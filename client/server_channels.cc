#include "client/server_channels.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "client/map_routing.h"

namespace topos::client {

bool IsRetryable(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::CANCELLED ||
         code == grpc::StatusCode::DEADLINE_EXCEEDED || code == grpc::StatusCode::ABORTED ||
         code == grpc::StatusCode::INTERNAL || code == grpc::StatusCode::UNKNOWN;
}

absl::Status ToAbsl(const grpc::Status& status) {
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

absl::StatusOr<std::unique_ptr<ServerChannels>> ServerChannels::Create(
    const std::vector<std::string>& targets, const ClientOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (targets.empty()) return absl::InvalidArgumentError("no server address given");
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, static_cast<int>(options.keepalive_time.count()));
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, static_cast<int>(options.keepalive_timeout.count()));
  // Keep pinging a quiet stream (a robot standing still): gRPC stops after
  // two pings without data by default, and the link would go unwatched.
  args.SetInt(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  // Reconnect within seconds when the link comes back (gRPC's default
  // back-off grows to 120 s).
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS,
              static_cast<int>(options.initial_backoff.count()));
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, static_cast<int>(options.initial_backoff.count()));
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, static_cast<int>(options.max_backoff.count()));
  args.SetMaxSendMessageSize(64 << 20);
  args.SetMaxReceiveMessageSize(64 << 20);
  std::vector<std::unique_ptr<Endpoint>> endpoints;
  for (const std::string& target : targets) {
    if (target.empty()) return absl::InvalidArgumentError("empty server address");
    auto endpoint = std::make_unique<Endpoint>();
    endpoint->target = target;
    absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
        CreateSecureChannel(target, options.security, args);
    if (!channel.ok()) return channel.status();
    endpoint->channel = *std::move(channel);
    endpoint->topos = v1::Topos::NewStub(endpoint->channel);
    endpoint->health = grpc::health::v1::Health::NewStub(endpoint->channel);
    endpoints.push_back(std::move(endpoint));
  }
  return std::unique_ptr<ServerChannels>(new ServerChannels(std::move(endpoints), options));
}

absl::StatusOr<ServerChannels::Endpoint*> ServerChannels::Connect(
    std::chrono::system_clock::time_point give_up) {
  size_t first;
  {
    absl::MutexLock lock(&mutex_);
    first = preferred_;
  }
  for (size_t i = 0; i < endpoints_.size(); ++i) {
    Endpoint* endpoint = endpoints_[(first + i) % endpoints_.size()].get();
    const auto now = std::chrono::system_clock::now();
    if (i > 0 && now >= give_up) break;
    const auto until = std::min(give_up, now + options_.connect_timeout);
    if (endpoint->channel->WaitForConnected(until)) {
      absl::MutexLock lock(&mutex_);
      preferred_ = (first + i) % endpoints_.size();
      return endpoint;
    }
  }
  return absl::UnavailableError(absl::StrCat("server unreachable at ", Describe()));
}

void ServerChannels::MarkFailed(const Endpoint* failed) {
  absl::MutexLock lock(&mutex_);
  for (size_t i = 0; i < endpoints_.size(); ++i) {
    if (endpoints_[i].get() == failed && preferred_ == i) {
      preferred_ = (i + 1) % endpoints_.size();
    }
  }
}

std::unique_ptr<grpc::ClientContext> ServerChannels::NewContext(
    std::chrono::system_clock::time_point deadline, const std::string& name) const {
  auto context = std::make_unique<grpc::ClientContext>();
  if (deadline != std::chrono::system_clock::time_point::max()) context->set_deadline(deadline);
  for (const auto& [key, value] : options_.metadata) context->AddMetadata(key, value);
  if (!name.empty()) SetMapHeader(name, context.get());
  return context;
}

std::string ServerChannels::Describe() const {
  std::vector<std::string> targets;
  for (const auto& endpoint : endpoints_) targets.push_back(endpoint->target);
  return absl::StrJoin(targets, ", ");
}

}  // namespace topos::client
