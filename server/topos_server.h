// ToposServer: the whole server process minus main() — the RocksDB store,
// the worker pool, the map registry, the gRPC server (Topos service, health,
// reflection) and, optionally, the Prometheus endpoint.
//
// Lifecycle: Start() opens the store first (health is only SERVING once the
// DB is open; a DB that fails to open means no server), then listens.
// Shutdown() marks health NOT_SERVING, refuses new calls, gives in-flight
// streams `drain_grace_ms` to end (after which they are cancelled and their
// sessions stored), then stops the workers and closes the DB cleanly.
//
// gRPC headers stay out of this header (pimpl). Thread-safe; Shutdown is
// idempotent and also run by the destructor.
#ifndef TOPOS_SERVER_TOPOS_SERVER_H_
#define TOPOS_SERVER_TOPOS_SERVER_H_

#include <memory>

#include "absl/status/statusor.h"
#include "server/metrics.h"
#include "server/server_options.h"

namespace topos::server {

class ToposServer {
 public:
  // FAILED_PRECONDITION when the listen address and the security settings
  // do not belong together (server/exposure.h; what is allowed only by
  // --allow-insecure is logged); errors of the TLS files and the credentials
  // file; FAILED_PRECONDITION / DATA_LOSS / UNAVAILABLE from the store;
  // UNAVAILABLE when an address cannot be bound.
  static absl::StatusOr<std::unique_ptr<ToposServer>> Start(const ServerOptions& options);

  ~ToposServer();
  ToposServer(const ToposServer&) = delete;
  ToposServer& operator=(const ToposServer&) = delete;

  // The bound gRPC port (useful with port 0).
  int port() const;
  // The bound metrics port; 0 without a metrics endpoint.
  int metrics_port() const;
  ServerMetrics& metrics();

  // SIGHUP: re-reads the TLS files and the credentials file. What fails to
  // load is reported and the old version stays in force; open streams keep
  // their connections, but a stream whose caller lost access ends.
  absl::Status Reload();

  void Shutdown();

 private:
  struct Impl;
  explicit ToposServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_TOPOS_SERVER_H_
