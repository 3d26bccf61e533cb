// topos-server --check-data-dir (server/data_dir_check.h): a directory the
// server wrote is consistent, including a map imported under a new id (whose
// events must name the new map); and the check finds planted damage, so it
// can fail.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/data_dir_check.h"
#include "server/topos_server.h"
#include "storage/map_store.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/navigate.pb.h"

namespace topos::testing {
namespace {

// Exports `from` and imports it as `to` over the API.
void CopyMap(topos::v1::Topos::Stub* stub, const std::string& from, const std::string& to) {
  std::vector<topos::v1::MapArchiveChunk> chunks;
  {
    grpc::ClientContext context;
    topos::v1::ExportMapRequest request;
    request.set_name("maps/" + from);
    auto reader = stub->ExportMap(&context, request);
    topos::v1::MapArchiveChunk chunk;
    while (reader->Read(&chunk)) chunks.push_back(chunk);
    ASSERT_TRUE(reader->Finish().ok());
  }
  grpc::ClientContext context;
  topos::v1::Map imported;
  auto writer = stub->ImportMap(&context, &imported);
  topos::v1::ImportMapRequest target;
  target.mutable_target()->set_map_id(to);
  ASSERT_TRUE(writer->Write(target));
  for (const auto& chunk : chunks) {
    topos::v1::ImportMapRequest request;
    *request.mutable_chunk() = chunk;
    ASSERT_TRUE(writer->Write(request));
  }
  writer->WritesDone();
  const grpc::Status status = writer->Finish();
  ASSERT_TRUE(status.ok()) << status.error_message();
}

class DataDirCheckTest : public ::testing::Test {
 protected:
  // Two maps the server wrote: "walked" (a robot learned four places, and
  // recognised some on a second walk) and "copied" (imported from it).
  void SetUp() override {
    auto server = server::ToposServer::Start(LoopbackOptions(data_dir()));
    ASSERT_TRUE(server.ok()) << server.status();
    auto stub = Connect((*server)->port());
    const topos::v1::Map map = CreateTestMap(stub.get(), "walked");
    const auto walk = SyntheticRun({0, 1, 2, 3}, 20, 6, map.descriptor_fingerprint());
    ASSERT_TRUE(RunSession(stub.get(), OpenFor(map.name(), "robot-a"), walk).status.ok());
    ASSERT_TRUE(RunSession(stub.get(), OpenFor(map.name(), "robot-b"), walk).status.ok());
    CopyMap(stub.get(), "walked", "copied");
  }

  std::string data_dir() const { return (dir_.path() / "db").string(); }

  ScratchDir dir_;
};

TEST_F(DataDirCheckTest, WhatTheServerWroteIsConsistentImportedMapsIncluded) {
  absl::StatusOr<server::DataDirReport> report = server::CheckDataDir(data_dir());
  ASSERT_TRUE(report.ok()) << report.status();
  for (const std::string& problem : report->problems) ADD_FAILURE() << problem;
  EXPECT_EQ(report->maps, 2);
  EXPECT_GE(report->places, 8);  // four or more per map
  EXPECT_GE(report->events, report->places);
  EXPECT_EQ(report->sessions, 4);
  for (const std::string& line : report->map_lines) std::printf("%s\n", line.c_str());
}

TEST_F(DataDirCheckTest, PlantedDamageIsFound) {
  {
    auto store = storage::MapStore::Open(data_dir(), storage::MapStoreOptions());
    ASSERT_TRUE(store.ok()) << store.status();
    // An event naming a place that was never stored, and a place count that
    // disagrees with the place records.
    topos::v1::NavigateEvent ghost;
    ghost.set_map("maps/walked");
    ghost.mutable_place_learned()->set_place("maps/walked/places/999");
    storage::MapWriteBatch batch;
    batch.map_id = "walked";
    batch.writes.push_back(
        {topos::v1::RECORD_KIND_EVENT, "00000000000fffff", ghost.SerializeAsString()});
    // A thumbnail of a place that was never stored.
    topos::v1::PlaceThumbnailRecord thumbnail;
    thumbnail.set_jpeg("\xff\xd8\xff\xd9");
    batch.writes.push_back(
        {topos::v1::RECORD_KIND_THUMBNAIL, "00000000000003e7", thumbnail.SerializeAsString()});
    auto map = (*store)->GetMap("copied");
    ASSERT_TRUE(map.ok());
    map->set_place_count(map->place_count() + 1);
    storage::MapWriteBatch recount;
    recount.map_id = "copied";
    recount.map = *map;
    ASSERT_TRUE((*store)->Write(batch).ok());
    ASSERT_TRUE((*store)->Write(recount).ok());
  }
  absl::StatusOr<server::DataDirReport> report = server::CheckDataDir(data_dir());
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->problems.size(), 3u);  // maps in id order: copied, walked
  EXPECT_NE(report->problems[0].find("map copied: place_count is"), std::string::npos)
      << report->problems[0];
  EXPECT_NE(report->problems[1].find("thumbnail 00000000000003e7 is of no stored place"),
            std::string::npos)
      << report->problems[1];
  EXPECT_NE(report->problems[2].find("maps/walked/places/999, which is not stored"),
            std::string::npos)
      << report->problems[2];
}

TEST_F(DataDirCheckTest, ADirectoryInUseOrMissingIsRefused) {
  auto server = server::ToposServer::Start(LoopbackOptions(data_dir()));
  ASSERT_TRUE(server.ok()) << server.status();
  EXPECT_EQ(server::CheckDataDir(data_dir()).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(server::CheckDataDir((dir_.path() / "absent").string()).status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace topos::testing
