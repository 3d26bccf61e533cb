// The x-topos-map routing header must agree with the map a request names
// (server/routing_header.h), on every RPC that names a map, over real
// loopback gRPC: a mismatch is INVALID_ARGUMENT naming the header; the
// matching header and no header are served.
#include <memory>
#include <string>

#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/loopback_server.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;

class RoutingHeaderTest : public LoopbackServerTest {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(LoopbackServerTest::SetUp());
    fingerprint_ = CreateTestMap(stub_.get(), "lab").descriptor_fingerprint();
    CreateTestMap(stub_.get(), "yard");
  }

  // A context whose header names `header_map` ("" = no header).
  static std::unique_ptr<grpc::ClientContext> With(const std::string& header_map) {
    auto context = std::make_unique<grpc::ClientContext>();
    if (!header_map.empty()) context->AddMetadata("x-topos-map", header_map);
    return context;
  }

  static void ExpectRefused(const grpc::Status& status, const std::string& rpc) {
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << rpc;
    EXPECT_THAT(status.error_message(), HasSubstr("x-topos-map")) << rpc;
    EXPECT_THAT(status.error_message(), HasSubstr("maps/lab")) << rpc;
  }

  static void ExpectOutcome(bool refused, const grpc::Status& status, const std::string& rpc) {
    if (refused) {
      ExpectRefused(status, rpc);
    } else {
      EXPECT_TRUE(status.ok()) << rpc << ": " << status.error_message();
    }
  }

  uint64_t fingerprint_ = 0;
};

TEST_F(RoutingHeaderTest, UnaryRpcsRefuseAHeaderNamingAnotherMap) {
  for (const std::string header : {"", "lab", "yard"}) {
    const bool refused = header == "yard";
    topos::v1::Map map;
    topos::v1::GetMapRequest get;
    get.set_name("maps/lab");
    grpc::Status s = stub_->GetMap(With(header).get(), get, &map);
    ExpectOutcome(refused, s, "GetMap");

    topos::v1::ListPlacesRequest list;
    list.set_parent("maps/lab");
    topos::v1::ListPlacesResponse places;
    s = stub_->ListPlaces(With(header).get(), list, &places);
    ExpectOutcome(refused, s, "ListPlaces");

    topos::v1::GetPlaceRequest place;
    place.set_name("maps/lab/places/1");
    topos::v1::Place ignored;
    s = stub_->GetPlace(With(header).get(), place, &ignored);
    if (refused) {
      ExpectRefused(s, "GetPlace");
    } else {
      EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << s.error_message();  // no places
    }

    topos::v1::RecognizeRequest recognize;
    recognize.set_map("maps/lab");
    *recognize.add_frames() = SyntheticRun({1}, 1, 0, fingerprint_)[0];
    topos::v1::RecognizeResponse recognized;
    s = stub_->Recognize(With(header).get(), recognize, &recognized);
    ExpectOutcome(refused, s, "Recognize");

    topos::v1::SetMapStateRequest state;
    state.set_name("maps/lab");
    state.set_state(topos::v1::MAP_STATE_ACTIVE);
    s = stub_->SetMapState(With(header).get(), state, &map);
    ExpectOutcome(refused, s, "SetMapState");
  }

  // CreateMap and DeleteMap: refused with the wrong header, nothing done.
  topos::v1::CreateMapRequest create;
  create.set_map_id("lab-2");
  topos::v1::Map map;
  ExpectRefused(stub_->CreateMap(With("yard").get(), create, &map), "CreateMap");
  create.set_map_id("lab");
  ExpectRefused(stub_->CreateMap(With("yard").get(), create, &map), "CreateMap");
  topos::v1::DeleteMapRequest del;
  del.set_name("maps/lab");
  topos::v1::DeleteMapResponse deleted;
  ExpectRefused(stub_->DeleteMap(With("yard").get(), del, &deleted), "DeleteMap");
  topos::v1::GetMapRequest get;
  get.set_name("maps/lab");
  EXPECT_TRUE(stub_->GetMap(With("").get(), get, &map).ok());
  EXPECT_TRUE(stub_->DeleteMap(With("lab").get(), del, &deleted).ok());
}

TEST_F(RoutingHeaderTest, StreamsRefuseAHeaderNamingAnotherMap) {
  // Navigate: the session is not opened.
  {
    auto context = With("yard");
    auto stream = stub_->Navigate(context.get());
    topos::v1::NavigateRequest open;
    *open.mutable_open() = OpenFor("maps/lab", "r1");
    stream->Write(open);
    stream->WritesDone();
    topos::v1::NavigateEvent event;
    while (stream->Read(&event)) EXPECT_FALSE(event.has_session_opened());
    ExpectRefused(stream->Finish(), "Navigate");
  }
  // WatchMap.
  {
    auto context = With("yard");
    topos::v1::WatchMapRequest request;
    request.set_map("maps/lab");
    auto reader = stub_->WatchMap(context.get(), request);
    topos::v1::NavigateEvent event;
    EXPECT_FALSE(reader->Read(&event));
    ExpectRefused(reader->Finish(), "WatchMap");
  }
  // ExportMap; then ImportMap of that archive under a header for another map.
  std::vector<topos::v1::MapArchiveChunk> chunks;
  {
    auto context = With("yard");
    topos::v1::ExportMapRequest request;
    request.set_name("maps/lab");
    auto reader = stub_->ExportMap(context.get(), request);
    topos::v1::MapArchiveChunk chunk;
    EXPECT_FALSE(reader->Read(&chunk));
    ExpectRefused(reader->Finish(), "ExportMap");

    auto good = With("lab");
    auto ok_reader = stub_->ExportMap(good.get(), request);
    while (ok_reader->Read(&chunk)) chunks.push_back(chunk);
    ASSERT_TRUE(ok_reader->Finish().ok());
  }
  {
    topos::v1::DeleteMapRequest del;
    del.set_name("maps/lab");
    topos::v1::DeleteMapResponse deleted;
    ASSERT_TRUE(stub_->DeleteMap(With("").get(), del, &deleted).ok());
    auto context = With("yard");
    topos::v1::Map imported;
    auto writer = stub_->ImportMap(context.get(), &imported);
    topos::v1::ImportMapRequest request;
    request.mutable_target()->set_map_id("lab");
    writer->Write(request);
    for (const auto& chunk : chunks) {
      *request.mutable_chunk() = chunk;
      if (!writer->Write(request)) break;
    }
    writer->WritesDone();
    ExpectRefused(writer->Finish(), "ImportMap");
    topos::v1::GetMapRequest get;
    get.set_name("maps/lab");
    EXPECT_EQ(stub_->GetMap(With("").get(), get, &imported).error_code(),
              grpc::StatusCode::NOT_FOUND);  // nothing was imported
  }
}

}  // namespace
}  // namespace topos::testing
