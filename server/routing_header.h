// The routing header: clients send the id of the map a request names in the
// `x-topos-map` metadata (client/map_routing.h), and a proxy in front of
// several servers routes on it (deploy/nginx, deploy/k8s/envoy.yaml). The
// server checks that the two agree: a header naming another map would have
// sent the request to that map's server — a NOT_FOUND there at best, at
// worst a GetOrCreateMap creating a namesake on the wrong server, splitting
// the map in two.
//
// Pure functions; thread-safe.
#ifndef TOPOS_SERVER_ROUTING_HEADER_H_
#define TOPOS_SERVER_ROUTING_HEADER_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "grpcpp/grpcpp.h"

namespace topos::server {

// The header's name, as client/map_routing.h sends it.
inline constexpr char kRoutingHeader[] = "x-topos-map";

// OK when `context` carries no x-topos-map header (a client that talks to
// the server directly) or only `map_id`; INVALID_ARGUMENT naming the header
// and both maps otherwise.
absl::Status CheckRoutingHeader(const grpc::ServerContextBase& context, const std::string& map_id);

// The same in two steps, for streams that decide on a worker thread: the
// header's values (usually none or one), copied while the call is read,
// then checked once the map is known.
std::vector<std::string> RoutingHeaderValues(const grpc::ServerContextBase& context);
absl::Status CheckRoutingHeader(const std::vector<std::string>& values, const std::string& map_id);

}  // namespace topos::server

#endif  // TOPOS_SERVER_ROUTING_HEADER_H_
