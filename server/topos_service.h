// ToposService: the topos.v1.Topos gRPC service (callback API).
//
// Unary methods run on the WorkerPool (they read and write RocksDB, which
// must not happen on gRPC's threads) and finish their DefaultReactor from
// there. Streaming methods are reactors: NavigateReactor
// (server/navigate_reactor.h) and the map stream reactors
// (server/map_stream_reactors.h).
//
// Ownership: borrows the ServiceEnv, which outlives the gRPC server.
// Thread-safe.
#ifndef TOPOS_SERVER_TOPOS_SERVICE_H_
#define TOPOS_SERVER_TOPOS_SERVICE_H_

#include <functional>

#include "absl/status/status.h"
#include "grpcpp/grpcpp.h"
#include "server/service_env.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::server {

class ToposService final : public topos::v1::Topos::CallbackService {
 public:
  explicit ToposService(ServiceEnv* env) : env_(env) {}

  grpc::ServerUnaryReactor* CreateMap(grpc::CallbackServerContext* context,
                                      const topos::v1::CreateMapRequest* request,
                                      topos::v1::Map* response) override;
  grpc::ServerUnaryReactor* GetMap(grpc::CallbackServerContext* context,
                                   const topos::v1::GetMapRequest* request,
                                   topos::v1::Map* response) override;
  grpc::ServerUnaryReactor* ListMaps(grpc::CallbackServerContext* context,
                                     const topos::v1::ListMapsRequest* request,
                                     topos::v1::ListMapsResponse* response) override;
  grpc::ServerUnaryReactor* DeleteMap(grpc::CallbackServerContext* context,
                                      const topos::v1::DeleteMapRequest* request,
                                      topos::v1::DeleteMapResponse* response) override;
  grpc::ServerBidiReactor<topos::v1::NavigateRequest, topos::v1::NavigateEvent>* Navigate(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* Recognize(grpc::CallbackServerContext* context,
                                      const topos::v1::RecognizeRequest* request,
                                      topos::v1::RecognizeResponse* response) override;
  grpc::ServerUnaryReactor* ListPlaces(grpc::CallbackServerContext* context,
                                       const topos::v1::ListPlacesRequest* request,
                                       topos::v1::ListPlacesResponse* response) override;
  grpc::ServerUnaryReactor* GetPlace(grpc::CallbackServerContext* context,
                                     const topos::v1::GetPlaceRequest* request,
                                     topos::v1::Place* response) override;
  grpc::ServerWriteReactor<topos::v1::NavigateEvent>* WatchMap(
      grpc::CallbackServerContext* context, const topos::v1::WatchMapRequest* request) override;
  grpc::ServerWriteReactor<topos::v1::MapArchiveChunk>* ExportMap(
      grpc::CallbackServerContext* context, const topos::v1::ExportMapRequest* request) override;
  grpc::ServerReadReactor<topos::v1::ImportMapRequest>* ImportMap(
      grpc::CallbackServerContext* context, topos::v1::Map* response) override;
  grpc::ServerUnaryReactor* SetMapState(grpc::CallbackServerContext* context,
                                        const topos::v1::SetMapStateRequest* request,
                                        topos::v1::Map* response) override;

 private:
  // Runs `handler` on the worker pool with the authenticated caller (or
  // finishes UNAUTHENTICATED without running it) and finishes the call with
  // its status, recording topos_rpc_duration_seconds{method,code}. Each
  // handler authorizes the caller on its map before looking the map up.
  grpc::ServerUnaryReactor* RunUnary(grpc::CallbackServerContext* context, const char* method,
                                     std::function<absl::Status(const Caller&)> handler);
  // The same on `pool` (RunUnary: the worker pool). A call whose deadline
  // passed or that was cancelled while it waited is not started.
  grpc::ServerUnaryReactor* RunOn(WorkerPool* pool, grpc::CallbackServerContext* context,
                                  const char* method, std::function<absl::Status(const Caller&)> handler);

  ServiceEnv* const env_;
};

// AIP-158 page size: 0 -> default, above max -> max, negative ->
// INVALID_ARGUMENT naming `field`.
absl::StatusOr<int> ResolvePageSize(int page_size, const std::string& field);

}  // namespace topos::server

#endif  // TOPOS_SERVER_TOPOS_SERVICE_H_
