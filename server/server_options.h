// ServerOptions: every setting of topos-server, from a topos.v1.ServerConfig
// (a --config file in text format, or simple key=value lines) overridden by
// command-line flags (--listen, --data-dir, ... : the ServerConfig field
// names with '-' for '_').
//
// Plain value types and pure functions; thread-safe.
#ifndef TOPOS_SERVER_SERVER_OPTIONS_H_
#define TOPOS_SERVER_SERVER_OPTIONS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/server_tls.h"
#include "server/service_env.h"
#include "topos/v1/server_config.pb.h"

namespace topos::server {

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";
  std::string data_dir = "./var/topos";
  // host:port of the Prometheus endpoint; empty = none.
  std::string metrics_listen;
  // 0 = hardware concurrency.
  int worker_threads = 0;
  int max_message_bytes = 16 << 20;
  int keepalive_time_ms = 30000;
  int keepalive_timeout_ms = 10000;
  int drain_grace_ms = 5000;
  // See ServerConfig.stream_window_bytes; 0 = gRPC's adaptive window.
  int stream_window_bytes = 256 << 10;
  // See ServerConfig.grpc_memory_bytes; 0 = no quota.
  int64_t grpc_memory_bytes = 0;
  // See ServerConfig.min_free_disk_bytes; 0 = no reserve.
  int64_t min_free_disk_bytes = 64 << 20;
  // See ServerConfig.rocksdb_write_buffer_bytes and
  // rocksdb_level0_compaction_trigger; 0 = RocksDB's defaults.
  int64_t rocksdb_write_buffer_bytes = 0;
  int rocksdb_level0_compaction_trigger = 0;
  ServiceLimits limits;
  // TLS when tls.cert_file is set; mutual TLS when tls.client_ca_file is too.
  TlsFiles tls;
  // Empty = open access (server/access_control.h).
  std::string credentials_file;
  // See server/exposure.h.
  bool allow_insecure = false;
};

// Parses a config file's contents: text-format ServerConfig, or key=value
// lines ('#' comments). INVALID_ARGUMENT naming the line or field.
absl::StatusOr<topos::v1::ServerConfig> ParseServerConfig(const std::string& contents);

// Reads and parses `path`.
absl::StatusOr<topos::v1::ServerConfig> LoadServerConfig(const std::string& path);

// Parses flags (argv[1..]) into a ServerConfig; `--config FILE` is returned
// separately. `--help` gives a NOT_FOUND status whose message is the usage.
// A bool flag (--allow-insecure) needs no value.
struct ParsedFlags {
  topos::v1::ServerConfig config;
  std::string config_file;
};
absl::StatusOr<ParsedFlags> ParseServerFlags(const std::vector<std::string>& args);

// Applies a config (unset / zero fields keep the defaults) and validates.
absl::StatusOr<ServerOptions> ToServerOptions(const topos::v1::ServerConfig& config);

// The --help text.
std::string ServerUsage();

}  // namespace topos::server

#endif  // TOPOS_SERVER_SERVER_OPTIONS_H_
