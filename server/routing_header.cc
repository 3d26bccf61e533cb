#include "server/routing_header.h"

#include "absl/strings/str_cat.h"

namespace topos::server {

std::vector<std::string> RoutingHeaderValues(const grpc::ServerContextBase& context) {
  std::vector<std::string> values;
  const auto& metadata = context.client_metadata();
  for (auto [it, end] = metadata.equal_range(kRoutingHeader); it != end; ++it) {
    values.emplace_back(it->second.data(), it->second.size());
  }
  return values;
}

absl::Status CheckRoutingHeader(const std::vector<std::string>& values,
                                const std::string& map_id) {
  for (const std::string& value : values) {
    if (value == map_id) continue;
    // The value is the client's, unchecked: bounded in the message.
    return absl::InvalidArgumentError(absl::StrCat(
        kRoutingHeader, " metadata: says \"", value.substr(0, 64), "\" but the request names maps/",
        map_id, "; a proxy routes on the header, so it must be the id of the map the request names"));
  }
  return absl::OkStatus();
}

absl::Status CheckRoutingHeader(const grpc::ServerContextBase& context,
                                const std::string& map_id) {
  return CheckRoutingHeader(RoutingHeaderValues(context), map_id);
}

}  // namespace topos::server
