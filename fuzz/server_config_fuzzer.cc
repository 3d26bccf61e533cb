// A --config file's contents: server/server_options.h's ParseServerConfig
// (text-format ServerConfig, else key=value lines), then ToServerOptions.
//
// Invariant: options that validate have no negative setting.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "server/server_options.h"

namespace {
void Check(bool condition) {
  if (!condition) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string contents(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<topos::v1::ServerConfig> config = topos::server::ParseServerConfig(contents);
  if (!config.ok()) {
    Check(config.status().code() == absl::StatusCode::kInvalidArgument);
    return 0;
  }
  absl::StatusOr<topos::server::ServerOptions> options = topos::server::ToServerOptions(*config);
  if (!options.ok()) return 0;
  Check(options->worker_threads > 0 && options->max_message_bytes > 0);
  Check(options->keepalive_time_ms > 0 && options->drain_grace_ms > 0);
  return 0;
}
