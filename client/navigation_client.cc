#include "client/navigation_client.h"

#include <chrono>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "client/server_channels.h"
#include "grpcpp/grpcpp.h"

namespace topos::client {
namespace {

using Clock = std::chrono::system_clock;

std::string MapName(const std::string& map_id) { return absl::StrCat("maps/", map_id); }

// A fresh idempotency key for CreateMap.
std::string NewRequestId() {
  std::random_device device;
  std::mt19937_64 random(static_cast<uint64_t>(device()) << 32 | device());
  return absl::StrCat("topos-client-", absl::Hex(random()), absl::Hex(random()));
}

// Runs one unary call on the first server that connects; an UNAVAILABLE
// answer (the server is draining, the link broke) moves on to the next
// address. `call` gets the endpoint and a context with the deadline,
// metadata and the routing header of `name` (the map the call names, "" for
// none) set.
template <typename Call>
absl::Status CallWithFailover(ServerChannels& channels, const std::string& name, Call call) {
  const ClientOptions& options = channels.options();
  absl::Status last = absl::UnavailableError("no server address");
  for (int attempt = 0; attempt < 2; ++attempt) {
    absl::StatusOr<ServerChannels::Endpoint*> endpoint =
        channels.Connect(Clock::now() + options.connect_timeout * 4);
    if (!endpoint.ok()) return endpoint.status();
    auto context = channels.NewContext(Clock::now() + options.rpc_timeout, name);
    grpc::Status s = call(**endpoint, context.get());
    if (s.error_code() != grpc::StatusCode::UNAVAILABLE) return ToAbsl(s);
    last = absl::UnavailableError(
        absl::StrCat("server ", (*endpoint)->target, ": ", s.error_message()));
    channels.MarkFailed(*endpoint);
  }
  return last;
}

class GrpcMapWatch final : public MapWatch {
 public:
  GrpcMapWatch(std::unique_ptr<grpc::ClientContext> context,
               std::unique_ptr<grpc::ClientReader<v1::NavigateEvent>> reader,
               NavigationClient::EventCallback on_event)
      : context_(std::move(context)), reader_(std::move(reader)), on_event_(std::move(on_event)) {
    thread_ = std::thread([this] {
      v1::NavigateEvent event;
      while (reader_->Read(&event)) {
        if (on_event_) on_event_(event);
      }
      grpc::Status status = reader_->Finish();
      absl::MutexLock lock(&mu_);
      status_ = ToAbsl(status);
      done_ = true;
    });
  }
  ~GrpcMapWatch() override {
    Cancel();
    if (thread_.joinable()) thread_.join();
  }

  void Cancel() override { context_->TryCancel(); }

  absl::Status Wait() override {
    absl::MutexLock lock(&mu_);
    mu_.Await(absl::Condition(&done_));
    return status_;
  }

  bool WaitFor(std::chrono::milliseconds timeout, absl::Status* status) override {
    absl::MutexLock lock(&mu_);
    if (!mu_.AwaitWithTimeout(absl::Condition(&done_), absl::FromChrono(timeout))) return false;
    *status = status_;
    return true;
  }

 private:
  std::unique_ptr<grpc::ClientContext> context_;
  std::unique_ptr<grpc::ClientReader<v1::NavigateEvent>> reader_;
  NavigationClient::EventCallback on_event_;
  std::thread thread_;
  absl::Mutex mu_;
  bool done_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status status_ ABSL_GUARDED_BY(mu_);
};

}  // namespace

NavigationClient::NavigationClient(std::unique_ptr<ServerChannels> channels)
    : channels_(std::move(channels)) {}
NavigationClient::~NavigationClient() = default;

absl::StatusOr<std::unique_ptr<NavigationClient>> NavigationClient::Create(
    const std::string& target, ClientOptions options) {
  return Create(std::vector<std::string>{target}, std::move(options));
}

absl::StatusOr<std::unique_ptr<NavigationClient>> NavigationClient::Create(
    const std::vector<std::string>& targets, ClientOptions options) {
  absl::StatusOr<std::unique_ptr<ServerChannels>> channels =
      ServerChannels::Create(targets, options);
  if (!channels.ok()) return channels.status();
  return std::unique_ptr<NavigationClient>(new NavigationClient(*std::move(channels)));
}

const ClientOptions& NavigationClient::options() const { return channels_->options(); }
std::string NavigationClient::targets() const { return channels_->Describe(); }

absl::StatusOr<v1::Map> NavigationClient::GetMap(const std::string& map_id) {
  v1::GetMapRequest request;
  request.set_name(MapName(map_id));
  v1::Map map;
  absl::Status s = CallWithFailover(*channels_, request.name(),
                                    [&](auto& endpoint, grpc::ClientContext* context) {
                                      return endpoint.topos->GetMap(context, request, &map);
                                    });
  if (!s.ok()) return s;
  return map;
}

absl::StatusOr<v1::Map> NavigationClient::CreateMap(const std::string& map_id, const v1::Map& map,
                                                    const std::string& request_id) {
  v1::CreateMapRequest request;
  request.set_map_id(map_id);
  *request.mutable_map() = map;
  // One id for every attempt: a retry after a lost answer returns the map
  // the first attempt created.
  request.set_request_id(request_id.empty() ? NewRequestId() : request_id);
  v1::Map created;
  absl::Status s = CallWithFailover(*channels_, request.map_id(),
                                    [&](auto& endpoint, grpc::ClientContext* context) {
                                      return endpoint.topos->CreateMap(context, request, &created);
                                    });
  if (!s.ok()) return s;
  return created;
}

absl::StatusOr<v1::Map> NavigationClient::GetOrCreateMap(const std::string& map_id,
                                                         const v1::MapConfig& config) {
  absl::StatusOr<v1::Map> got = GetMap(map_id);
  if (!absl::IsNotFound(got.status())) return got;
  v1::Map map;
  *map.mutable_config() = config;
  absl::StatusOr<v1::Map> created = CreateMap(map_id, map);
  // Another robot created it in between.
  if (absl::IsAlreadyExists(created.status())) return GetMap(map_id);
  return created;
}

absl::StatusOr<std::vector<v1::Map>> NavigationClient::ListMaps() {
  std::vector<v1::Map> maps;
  v1::ListMapsRequest request;
  request.set_page_size(1000);
  do {
    v1::ListMapsResponse response;
    absl::Status s =
        CallWithFailover(*channels_, "", [&](auto& endpoint, grpc::ClientContext* context) {
          return endpoint.topos->ListMaps(context, request, &response);
        });
    if (!s.ok()) return s;
    for (v1::Map& map : *response.mutable_maps()) maps.push_back(std::move(map));
    request.set_page_token(response.next_page_token());
  } while (!request.page_token().empty());
  return maps;
}

absl::Status NavigationClient::DeleteMap(const std::string& map_id) {
  v1::DeleteMapRequest request;
  request.set_name(MapName(map_id));
  v1::DeleteMapResponse response;
  return CallWithFailover(*channels_, request.name(),
                          [&](auto& endpoint, grpc::ClientContext* context) {
                            return endpoint.topos->DeleteMap(context, request, &response);
                          });
}

absl::StatusOr<v1::Map> NavigationClient::SetMapState(const std::string& map_id,
                                                      v1::MapState state,
                                                      const std::string& reason) {
  v1::SetMapStateRequest request;
  request.set_name(MapName(map_id));
  request.set_state(state);
  request.set_reason(reason);
  v1::Map response;
  absl::Status s = CallWithFailover(*channels_, request.name(),
                                    [&](auto& endpoint, grpc::ClientContext* context) {
                                      return endpoint.topos->SetMapState(context, request, &response);
                                    });
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<std::vector<v1::Place>> NavigationClient::ListPlaces(const std::string& map_id,
                                                                    v1::PlaceView view) {
  std::vector<v1::Place> places;
  v1::ListPlacesRequest request;
  request.set_parent(MapName(map_id));
  request.set_page_size(1000);
  request.set_view(view);
  do {
    v1::ListPlacesResponse response;
    absl::Status s = CallWithFailover(
        *channels_, request.parent(), [&](auto& endpoint, grpc::ClientContext* context) {
          return endpoint.topos->ListPlaces(context, request, &response);
        });
    if (!s.ok()) return s;
    for (v1::Place& place : *response.mutable_places()) places.push_back(std::move(place));
    request.set_page_token(response.next_page_token());
  } while (!request.page_token().empty());
  return places;
}

absl::StatusOr<v1::Place> NavigationClient::GetPlace(const std::string& map_id,
                                                     const std::string& place_id,
                                                     v1::PlaceView view) {
  v1::GetPlaceRequest request;
  request.set_name(absl::StrCat(MapName(map_id), "/places/", place_id));
  request.set_view(view);
  v1::Place place;
  absl::Status s = CallWithFailover(*channels_, request.name(),
                                    [&](auto& endpoint, grpc::ClientContext* context) {
                                      return endpoint.topos->GetPlace(context, request, &place);
                                    });
  if (!s.ok()) return s;
  return place;
}

absl::StatusOr<v1::RecognizeResponse> NavigationClient::Recognize(
    const std::string& map_id, const std::vector<v1::Frame>& frames) {
  v1::RecognizeRequest request;
  request.set_map(MapName(map_id));
  for (const v1::Frame& frame : frames) *request.add_frames() = frame;
  v1::RecognizeResponse response;
  absl::Status s = CallWithFailover(*channels_, request.map(),
                                    [&](auto& endpoint, grpc::ClientContext* context) {
                                      return endpoint.topos->Recognize(context, request, &response);
                                    });
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<std::unique_ptr<NavigateStream>> NavigationClient::OpenSession(
    const std::string& map_id, const std::string& robot_id, EventCallback on_event) {
  return NavigateStream::Open(channels_.get(), MapName(map_id), robot_id, std::move(on_event));
}

absl::StatusOr<std::unique_ptr<MapWatch>> NavigationClient::Watch(const std::string& map_id,
                                                                  bool include_frame_results,
                                                                  EventCallback on_event) {
  absl::StatusOr<ServerChannels::Endpoint*> endpoint =
      channels_->Connect(Clock::now() + options().connect_timeout * 4);
  if (!endpoint.ok()) return endpoint.status();
  v1::WatchMapRequest request;
  request.set_map(MapName(map_id));
  request.set_include_frame_results(include_frame_results);
  auto context = channels_->NewContext(Clock::time_point::max(), request.map());
  auto reader = (*endpoint)->topos->WatchMap(context.get(), request);
  // The initial metadata comes once the watch is registered (or the call
  // ended: an unknown map; Wait says so).
  reader->WaitForInitialMetadata();
  return std::unique_ptr<MapWatch>(
      new GrpcMapWatch(std::move(context), std::move(reader), std::move(on_event)));
}

absl::Status NavigationClient::ExportMap(
    const std::string& map_id,
    const std::function<absl::Status(const v1::MapArchiveChunk&)>& on_chunk) {
  absl::StatusOr<ServerChannels::Endpoint*> endpoint =
      channels_->Connect(Clock::now() + options().connect_timeout * 4);
  if (!endpoint.ok()) return endpoint.status();
  v1::ExportMapRequest request;
  request.set_name(MapName(map_id));
  auto context = channels_->NewContext(Clock::now() + options().transfer_timeout, request.name());
  auto reader = (*endpoint)->topos->ExportMap(context.get(), request);
  v1::MapArchiveChunk chunk;
  absl::Status handled = absl::OkStatus();
  while (reader->Read(&chunk)) {
    handled = on_chunk(chunk);
    if (!handled.ok()) {
      context->TryCancel();
      break;
    }
  }
  grpc::Status s = reader->Finish();
  if (!handled.ok()) return handled;
  return ToAbsl(s);
}

absl::StatusOr<v1::Map> NavigationClient::ImportMap(
    const std::string& map_id,
    const std::function<absl::StatusOr<v1::MapArchiveChunk>()>& next_chunk) {
  absl::StatusOr<ServerChannels::Endpoint*> endpoint =
      channels_->Connect(Clock::now() + options().connect_timeout * 4);
  if (!endpoint.ok()) return endpoint.status();
  auto context = channels_->NewContext(Clock::now() + options().transfer_timeout, map_id);
  v1::Map map;
  auto writer = (*endpoint)->topos->ImportMap(context.get(), &map);
  v1::ImportMapRequest first;
  first.mutable_target()->set_map_id(map_id);
  bool open = writer->Write(first);
  absl::Status read = absl::OkStatus();
  while (open) {
    absl::StatusOr<v1::MapArchiveChunk> chunk = next_chunk();
    if (absl::IsOutOfRange(chunk.status())) break;
    if (!chunk.ok()) {
      read = chunk.status();
      context->TryCancel();
      break;
    }
    v1::ImportMapRequest request;
    *request.mutable_chunk() = *std::move(chunk);
    open = writer->Write(request);
  }
  if (read.ok()) writer->WritesDone();
  grpc::Status s = writer->Finish();
  if (!read.ok()) return read;
  if (!s.ok()) return ToAbsl(s);
  return map;
}

absl::StatusOr<bool> NavigationClient::Health(const std::string& service) {
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  absl::Status s =
      CallWithFailover(*channels_, "", [&](auto& endpoint, grpc::ClientContext* context) {
        return endpoint.health->Check(context, request, &response);
      });
  if (!s.ok()) return s;
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING;
}

}  // namespace topos::client
