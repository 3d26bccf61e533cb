#include "server/topos_server.h"

#include <chrono>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "base/status_macros.h"
#include "base/version.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "grpcpp/resource_quota.h"
#include "prometheus/exposer.h"
#include "server/access_control.h"
#include "server/exposure.h"
#include "server/map_registry.h"
#include "server/server_tls.h"
#include "server/service_env.h"
#include "server/topos_service.h"
#include "server/worker_pool.h"
#include "storage/map_store.h"

namespace topos::server {

struct ToposServer::Impl {
  ServerOptions options;
  std::unique_ptr<ServerTls> tls;  // null for plaintext
  std::unique_ptr<AccessControl> access;
  std::unique_ptr<storage::MapStore> store;
  std::unique_ptr<ServerMetrics> metrics;
  std::unique_ptr<WorkerPool> pool;
  std::unique_ptr<WorkerPool> query_pool;
  std::unique_ptr<MapRegistry> registry;
  std::unique_ptr<ServiceEnv> env;
  std::unique_ptr<ToposService> service;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<prometheus::Exposer> exposer;
  int port = 0;
  int metrics_port = 0;
  // Shutdown runs once: callers (main, tests, the destructor) may call it
  // again, from any thread.
  absl::Mutex shutdown_mutex;
  bool shut_down ABSL_GUARDED_BY(shutdown_mutex) = false;
};

ToposServer::ToposServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ToposServer::~ToposServer() { Shutdown(); }

namespace {

storage::MapStoreOptions StoreOptions(const ServerOptions& options) {
  storage::MapStoreOptions store;
  store.min_free_disk_bytes =
      static_cast<uint64_t>(std::max<int64_t>(0, options.min_free_disk_bytes));
  store.write_buffer_bytes = static_cast<uint64_t>(options.rocksdb_write_buffer_bytes);
  store.level0_compaction_trigger = options.rocksdb_level0_compaction_trigger;
  return store;
}

// civetweb (under prometheus::Exposer) gives each accepted connection one
// of its threads until the request has arrived. With its defaults (2
// threads, 30 s to send a request) two idle TCP connections blocked every
// scrape; now an idle connection holds one of 8 threads for at most 3 s.
constexpr char kMetricsThreads[] = "8";
constexpr char kMetricsRequestTimeoutMs[] = "3000";

std::vector<std::string> ExposerOptions(const std::string& listen) {
  return {"listening_ports",    listen, "num_threads", kMetricsThreads, "request_timeout_ms",
          kMetricsRequestTimeoutMs};
}

}  // namespace

absl::StatusOr<std::unique_ptr<ToposServer>> ToposServer::Start(const ServerOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  const bool tls = !options.tls.cert_file.empty();
  TOPOS_ASSIGN_OR_RETURN(
      std::vector<std::string> exposure_notes,
      CheckExposure(options.listen, SecuritySettings{.tls = tls,
                                                     .mutual_tls = !options.tls.client_ca_file.empty(),
                                                     .credentials_file = !options.credentials_file.empty(),
                                                     .allow_insecure = options.allow_insecure}));
  if (tls) {
    TOPOS_ASSIGN_OR_RETURN(impl->tls, ServerTls::Create(options.tls));
  }
  TOPOS_ASSIGN_OR_RETURN(impl->access, AccessControl::Create(options.credentials_file));
  for (const std::string& note : exposure_notes) std::cerr << "topos-server: " << note << "\n";
  TOPOS_ASSIGN_OR_RETURN(impl->store,
                         storage::MapStore::Open(options.data_dir, StoreOptions(options)));
  impl->metrics = std::make_unique<ServerMetrics>(std::string(topos::Version()));
  impl->pool = std::make_unique<WorkerPool>(std::max(1, options.worker_threads));
  impl->registry = std::make_unique<MapRegistry>(impl->store.get(), impl->metrics.get());
  ServiceLimits limits = options.limits;
  limits.max_message_bytes = options.max_message_bytes;
  impl->env = std::make_unique<ServiceEnv>(impl->registry.get(), impl->pool.get(),
                                           impl->metrics.get(), impl->access.get(), limits);
  // Half the workers for Recognize, so queries cannot starve streams.
  impl->query_pool = std::make_unique<WorkerPool>(std::max(1, options.worker_threads / 2));
  impl->env->query_pool = impl->query_pool.get();
  impl->service = std::make_unique<ToposService>(impl->env.get());

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen,
                           tls ? impl->tls->credentials() : grpc::InsecureServerCredentials(),
                           &impl->port);
  builder.RegisterService(impl->service.get());
  builder.SetMaxReceiveMessageSize(options.max_message_bytes);
  builder.SetMaxSendMessageSize(options.max_message_bytes);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, options.keepalive_time_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options.keepalive_timeout_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  // Robots' keepalive pings (>= 10 s apart) must not count as abuse.
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS, 30 * 60 * 1000);
  if (options.stream_window_bytes > 0) {
    // A fixed window: BDP probing would grow it past the bound.
    builder.AddChannelArgument(GRPC_ARG_HTTP2_BDP_PROBE, 0);
    builder.AddChannelArgument(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, options.stream_window_bytes);
  }
  if (options.grpc_memory_bytes > 0) {
    grpc::ResourceQuota quota("topos-server");
    quota.Resize(static_cast<size_t>(options.grpc_memory_bytes));
    builder.SetResourceQuota(quota);
  }
  impl->server = builder.BuildAndStart();
  if (impl->server == nullptr || impl->port == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", options.listen));
  }
  if (!options.metrics_listen.empty()) {
    try {
      impl->exposer = std::make_unique<prometheus::Exposer>(ExposerOptions(options.metrics_listen));
      impl->exposer->RegisterCollectable(impl->metrics->registry());
      const auto ports = impl->exposer->GetListeningPorts();
      impl->metrics_port = ports.empty() ? 0 : ports.front();
    } catch (const std::exception& e) {
      impl->server->Shutdown(std::chrono::system_clock::now());
      return absl::UnavailableError(
          absl::StrCat("cannot serve metrics on ", options.metrics_listen, ": ", e.what()));
    }
  }
  // The DB is open and the service registered: only now report SERVING.
  impl->server->GetHealthCheckService()->SetServingStatus(true);
  return std::unique_ptr<ToposServer>(new ToposServer(std::move(impl)));
}

absl::Status ToposServer::Reload() {
  absl::Status status;
  if (impl_->tls != nullptr) status.Update(impl_->tls->Reload());
  status.Update(impl_->access->Reload());
  return status;
}

int ToposServer::port() const { return impl_->port; }
int ToposServer::metrics_port() const { return impl_->metrics_port; }
ServerMetrics& ToposServer::metrics() { return *impl_->metrics; }

void ToposServer::Shutdown() {
  absl::MutexLock lock(&impl_->shutdown_mutex);
  if (impl_->shut_down) return;
  impl_->shut_down = true;
  impl_->env->draining = true;
  impl_->server->GetHealthCheckService()->SetServingStatus(false);
  // Watches never end by themselves: end them now rather than after the
  // grace period, which is for robots' streams to finish their work.
  impl_->registry->EndAllWatchers(absl::UnavailableError("the server is shutting down"));
  // In-flight streams get the grace period, then are cancelled; Shutdown
  // returns once every reactor has finished (their sessions stored by the
  // still-running worker pool).
  impl_->server->Shutdown(std::chrono::system_clock::now() +
                          std::chrono::milliseconds(impl_->options.drain_grace_ms));
  impl_->server->Wait();
  impl_->server.reset();
  impl_->query_pool.reset();  // runs what is queued (cancelled by now: short), joins
  impl_->pool.reset();        // runs what is queued, joins
  impl_->exposer.reset();
  impl_->service.reset();
  impl_->env.reset();
  impl_->registry.reset();
  impl_->store.reset();  // closes RocksDB
}

}  // namespace topos::server
