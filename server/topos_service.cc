#include "server/topos_service.h"

#include <chrono>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "base/field_status.h"
#include "base/status_macros.h"
#include "core/subplaces.h"
#include "server/describe_frame.h"
#include "server/map_stream_reactors.h"
#include "server/navigate_reactor.h"
#include "server/place_views.h"
#include "server/resource_names.h"
#include "server/routing_header.h"

namespace topos::server {
namespace {

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 1000;
constexpr size_t kMaxPlacePageBytes = 3 << 20;  // ListPlaces (TrimToPageBytes)

// Page tokens are opaque to clients; inside they are "m:" + last map id or
// "p:" + last place id, so a token of one list is refused by the other.
constexpr char kMapTokenPrefix[] = "m:";
constexpr char kPlaceTokenPrefix[] = "p:";

}  // namespace

absl::StatusOr<int> ResolvePageSize(int page_size, const std::string& field) {
  if (page_size < 0) return InvalidField(field, "must not be negative");
  if (page_size == 0) return kDefaultPageSize;
  return std::min(page_size, kMaxPageSize);
}

namespace {

// Not OK once the client cancelled the call or its deadline passed: work
// for it would be thrown away.
absl::Status CallStillWanted(grpc::CallbackServerContext* context) {
  if (std::chrono::system_clock::now() >= context->deadline()) {
    return absl::DeadlineExceededError("the call's deadline passed");
  }
  if (context->IsCancelled()) return absl::CancelledError("the client cancelled the call");
  return absl::OkStatus();
}

}  // namespace

grpc::ServerUnaryReactor* ToposService::RunUnary(grpc::CallbackServerContext* context,
                                                 const char* method,
                                                 std::function<absl::Status(const Caller&)> handler) {
  return RunOn(env_->pool, context, method, std::move(handler));
}

grpc::ServerUnaryReactor* ToposService::RunOn(WorkerPool* pool,
                                              grpc::CallbackServerContext* context,
                                              const char* method,
                                              std::function<absl::Status(const Caller&)> handler) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const auto start = std::chrono::steady_clock::now();
  if (env_->draining.load()) {
    reactor->Finish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down"));
    return reactor;
  }
  pool->Submit([this, context, reactor, method, start, handler = std::move(handler)] {
    // Who first: a caller without valid credentials learns nothing else,
    // not even whether its request was well formed.
    absl::StatusOr<Caller> caller = env_->access->Authenticate(CredentialsOf(*context));
    absl::Status status = caller.ok() ? CallStillWanted(context) : caller.status();
    if (status.ok()) status = handler(*caller);
    env_->metrics->ObserveRpc(
        method, CodeName(static_cast<int>(status.code())),
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    reactor->Finish(ToGrpcStatus(status));
  });
  return reactor;
}

grpc::ServerUnaryReactor* ToposService::CreateMap(grpc::CallbackServerContext* context,
                                                  const topos::v1::CreateMapRequest* request,
                                                  topos::v1::Map* response) {
  return RunUnary(context, "CreateMap", [this, context, request, response](const Caller& caller) -> absl::Status {
    if (!IsValidMapId(request->map_id())) {
      return InvalidField("map_id", "must match [a-z][a-z0-9-]{0,62}");
    }
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context, request->map_id()));
    TOPOS_RETURN_IF_ERROR(AccessControl::Authorize(caller, request->map_id(), Role::ROLE_ADMIN));
    TOPOS_ASSIGN_OR_RETURN(*response, env_->registry->Create(request->map_id(), request->map(),
                                                             request->request_id()));
    return absl::OkStatus();
  });
}

grpc::ServerUnaryReactor* ToposService::GetMap(grpc::CallbackServerContext* context,
                                               const topos::v1::GetMapRequest* request,
                                               topos::v1::Map* response) {
  return RunUnary(context, "GetMap", [this, context, request, response](const Caller& caller) -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(std::string map_id, ParseMapName(request->name(), "name"));
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context, map_id));
    TOPOS_RETURN_IF_ERROR(AccessControl::Authorize(caller, map_id, Role::ROLE_READ));
    TOPOS_ASSIGN_OR_RETURN(*response, env_->registry->store().GetMap(map_id));
    return absl::OkStatus();
  });
}

grpc::ServerUnaryReactor* ToposService::ListMaps(grpc::CallbackServerContext* context,
                                                 const topos::v1::ListMapsRequest* request,
                                                 topos::v1::ListMapsResponse* response) {
  return RunUnary(context, "ListMaps", [this, request, response](const Caller& caller) -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(int page_size, ResolvePageSize(request->page_size(), "page_size"));
    std::string after;
    if (!request->page_token().empty()) {
      const std::string& token = request->page_token();
      if (token.rfind(kMapTokenPrefix, 0) != 0 || !IsValidMapId(token.substr(2))) {
        return InvalidField("page_token", "is not a token from ListMaps");
      }
      after = token.substr(2);
    }
    // Only the maps the caller may read, in pages of readable maps: the
    // store is scanned in batches until a page and one more are found, and
    // the token names the last map returned (never an unreadable one).
    std::vector<std::pair<std::string, topos::v1::Map>> readable;
    while (static_cast<int>(readable.size()) <= page_size) {
      TOPOS_ASSIGN_OR_RETURN(auto batch, env_->registry->store().ListMaps(after, page_size + 1));
      if (batch.empty()) break;
      const bool last_batch = static_cast<int>(batch.size()) < page_size + 1;
      after = batch.back().first;  // before the entries are moved out
      for (auto& entry : batch) {
        if (AccessControl::Authorize(caller, entry.first, Role::ROLE_READ).ok()) {
          readable.push_back(std::move(entry));
        }
      }
      if (last_batch) break;
    }
    const bool more = static_cast<int>(readable.size()) > page_size;
    if (more) readable.resize(page_size);
    for (auto& [id, map] : readable) *response->add_maps() = std::move(map);
    if (more) response->set_next_page_token(absl::StrCat(kMapTokenPrefix, readable.back().first));
    return absl::OkStatus();
  });
}

grpc::ServerUnaryReactor* ToposService::DeleteMap(grpc::CallbackServerContext* context,
                                                  const topos::v1::DeleteMapRequest* request,
                                                  topos::v1::DeleteMapResponse*) {
  return RunUnary(context, "DeleteMap", [this, context, request](const Caller& caller) -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(std::string map_id, ParseMapName(request->name(), "name"));
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context, map_id));
    TOPOS_RETURN_IF_ERROR(AccessControl::Authorize(caller, map_id, Role::ROLE_ADMIN));
    return env_->registry->Delete(map_id);
  });
}

grpc::ServerUnaryReactor* ToposService::SetMapState(grpc::CallbackServerContext* context,
                                                    const topos::v1::SetMapStateRequest* request,
                                                    topos::v1::Map* response) {
  return RunUnary(context, "SetMapState", [this, context, request, response](const Caller& caller) -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(std::string map_id, ParseMapName(request->name(), "name"));
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context, map_id));
    TOPOS_RETURN_IF_ERROR(AccessControl::Authorize(caller, map_id, Role::ROLE_ADMIN));
    TOPOS_ASSIGN_OR_RETURN(*response,
                           env_->registry->SetState(map_id, request->state(), request->reason()));
    return absl::OkStatus();
  });
}

grpc::ServerBidiReactor<topos::v1::NavigateRequest, topos::v1::NavigateEvent>*
ToposService::Navigate(grpc::CallbackServerContext* context) {
  return new NavigateReactor(env_, context);
}

grpc::ServerUnaryReactor* ToposService::Recognize(grpc::CallbackServerContext* context,
                                                  const topos::v1::RecognizeRequest* request,
                                                  topos::v1::RecognizeResponse* response) {
  WorkerPool* pool = env_->query_pool != nullptr ? env_->query_pool : env_->pool;
  return RunOn(pool, context, "Recognize", [this, context, request, response](const Caller& caller) -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(std::string map_id, ParseMapName(request->map(), "map"));
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context, map_id));
    TOPOS_RETURN_IF_ERROR(AccessControl::Authorize(caller, map_id, Role::ROLE_READ));
    if (request->frames_size() == 0 || request->frames_size() > env_->limits.max_recognize_frames) {
      return InvalidField(
          "frames", absl::StrCat("must hold 1 to ", env_->limits.max_recognize_frames, " frames"));
    }
    TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<MapRuntime> runtime, env_->registry->Get(map_id));
    std::vector<uint64_t> ids;
    std::vector<std::vector<float>> descriptors;
    for (int i = 0; i < request->frames_size(); ++i) {
      // Each frame is a decode and a descriptor: stop as soon as nobody
      // waits for the answer.
      TOPOS_RETURN_IF_ERROR(CallStillWanted(context));
      TOPOS_ASSIGN_OR_RETURN(FrameFeatures features,
                             DescribeFrame(request->frames(i), runtime->extractor(), env_->decoder,
                                           runtime->decode_options(),
                                           absl::StrCat("frames[", i, "]"), env_->metrics));
      ids.push_back(request->frames(i).sequence_number());
      // The memory holds the detector's place view of each frame.
      const std::span<const float> view =
          runtime->options().detector.PlaceView(features.descriptor);
      descriptors.emplace_back(view.begin(), view.end());
    }
    TOPOS_ASSIGN_OR_RETURN(
        DetectedPlace place,
        topos::PlaceFromDescriptors(std::move(ids), std::move(descriptors),
                                    runtime->options().detector.max_outlier_cluster_size));
    TOPOS_ASSIGN_OR_RETURN(Recognition recognition, runtime->writer().Recognize(place));
    response->set_recognized(recognition.recognized);
    if (recognition.recognized) response->set_place(PlaceName(map_id, recognition.place_id));
    response->set_place_subplace_index(recognition.recognized ? recognition.subplace : -1);
    response->set_score(recognition.score);
    for (size_t i = 0; i < place.subplaces.size(); ++i) {
      auto* subplace = response->add_query_subplaces();
      subplace->set_index(static_cast<int>(i));
      for (int member : place.subplaces[i].members) {
        subplace->add_sequence_numbers(place.frame_ids[member]);
      }
    }
    return absl::OkStatus();
  });
}

grpc::ServerUnaryReactor* ToposService::ListPlaces(grpc::CallbackServerContext* context,
                                                   const topos::v1::ListPlacesRequest* request,
                                                   topos::v1::ListPlacesResponse* response) {
  return RunUnary(context, "ListPlaces", [this, context, request, response](const Caller& caller) -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(std::string map_id, ParseMapName(request->parent(), "parent"));
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context, map_id));
    TOPOS_RETURN_IF_ERROR(AccessControl::Authorize(caller, map_id, Role::ROLE_READ));
    TOPOS_ASSIGN_OR_RETURN(int page_size, ResolvePageSize(request->page_size(), "page_size"));
    uint64_t after = 0;
    if (!request->page_token().empty()) {
      const std::string& token = request->page_token();
      if (token.rfind(kPlaceTokenPrefix, 0) != 0 || !absl::SimpleAtoi(token.substr(2), &after)) {
        return InvalidField("page_token", "is not a token from ListPlaces");
      }
    }
    TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<MapRuntime> runtime, env_->registry->Get(map_id));
    const topos::v1::PlaceView view = request->view() == topos::v1::PLACE_VIEW_FULL
                                          ? topos::v1::PLACE_VIEW_FULL
                                          : topos::v1::PLACE_VIEW_BASIC;
    TOPOS_ASSIGN_OR_RETURN(std::vector<ListedPlace> places,
                           runtime->writer().ListPlaces(after, page_size + 1, view));
    bool more = static_cast<int>(places.size()) > page_size;
    if (more) places.resize(page_size);
    // Full-view places carry means and a thumbnail of up to 8 KiB: a page
    // ends near kMaxPlacePageBytes, so a client with gRPC's default 4 MiB
    // receive limit reads every page.
    if (TrimToPageBytes(&places, kMaxPlacePageBytes)) more = true;
    for (ListedPlace& listed : places) *response->add_places() = std::move(listed.place);
    if (more) response->set_next_page_token(absl::StrCat(kPlaceTokenPrefix, places.back().id));
    return absl::OkStatus();
  });
}

grpc::ServerUnaryReactor* ToposService::GetPlace(grpc::CallbackServerContext* context,
                                                 const topos::v1::GetPlaceRequest* request,
                                                 topos::v1::Place* response) {
  return RunUnary(context, "GetPlace", [this, context, request, response](const Caller& caller) -> absl::Status {
    TOPOS_ASSIGN_OR_RETURN(PlaceRef ref, ParsePlaceName(request->name(), "name"));
    TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context, ref.map_id));
    TOPOS_RETURN_IF_ERROR(AccessControl::Authorize(caller, ref.map_id, Role::ROLE_READ));
    TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<MapRuntime> runtime, env_->registry->Get(ref.map_id));
    const topos::v1::PlaceView view = request->view() == topos::v1::PLACE_VIEW_BASIC
                                          ? topos::v1::PLACE_VIEW_BASIC
                                          : topos::v1::PLACE_VIEW_FULL;
    TOPOS_ASSIGN_OR_RETURN(*response, runtime->writer().GetPlace(ref.place_id, view));
    return absl::OkStatus();
  });
}

grpc::ServerWriteReactor<topos::v1::NavigateEvent>* ToposService::WatchMap(
    grpc::CallbackServerContext* context, const topos::v1::WatchMapRequest* request) {
  return new WatchMapReactor(env_, context, request);
}

grpc::ServerWriteReactor<topos::v1::MapArchiveChunk>* ToposService::ExportMap(
    grpc::CallbackServerContext* context, const topos::v1::ExportMapRequest* request) {
  return new ExportMapReactor(env_, context, request);
}

grpc::ServerReadReactor<topos::v1::ImportMapRequest>* ToposService::ImportMap(
    grpc::CallbackServerContext* context, topos::v1::Map* response) {
  return new ImportMapReactor(env_, context, response);
}

}  // namespace topos::server
