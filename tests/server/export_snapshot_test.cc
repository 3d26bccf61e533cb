// ExportMap over real loopback gRPC and a real RocksDB: an export is one
// store snapshot, taken without the map's lock, so a stalled exporter never
// holds up the map's writers and every archive is a complete map state.
#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/loopback_server.h"
#include "tests/support/test_data.h"
#include "topos/v1/map_archive.pb.h"
#include "topos/v1/memory_state.pb.h"

namespace topos::testing {
namespace {

using topos::v1::MapArchive;
using topos::v1::MapArchiveChunk;
using topos::v1::NavigateEvent;

// Reads an export stream to its end; the archive, or an error.
absl::StatusOr<MapArchive> ReadArchive(grpc::ClientReader<MapArchiveChunk>* reader,
                                       std::vector<MapArchiveChunk>* chunks) {
  MapArchiveChunk chunk;
  std::string data;
  while (reader->Read(&chunk)) {
    if (chunk.has_data()) data += chunk.data();
    chunks->push_back(chunk);
  }
  const grpc::Status status = reader->Finish();
  if (!status.ok()) return absl::UnknownError(status.error_message());
  MapArchive archive;
  if (!archive.ParseFromString(data)) return absl::DataLossError("archive does not parse");
  return archive;
}

absl::StatusOr<MapArchive> Export(topos::v1::Topos::Stub* stub, const std::string& map,
                                  std::vector<MapArchiveChunk>* chunks) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  topos::v1::ExportMapRequest request;
  request.set_name(map);
  auto reader = stub->ExportMap(&context, request);
  return ReadArchive(reader.get(), chunks);
}

// The archive is one state of the map: its Map's place count matches the
// place records, the tree has one internal node per merge, and the memory
// header's next id follows the places.
void ExpectConsistent(const MapArchive& archive) {
  int places = 0, nodes = 0;
  std::optional<topos::v1::MemoryState> header;
  for (const auto& record : archive.records()) {
    if (record.kind() == topos::v1::RECORD_KIND_PLACE) ++places;
    if (record.kind() != topos::v1::RECORD_KIND_TREE) continue;
    if (record.key() == "header") {
      header.emplace();
      ASSERT_TRUE(header->ParseFromString(record.value()));
    } else {
      ++nodes;
    }
  }
  EXPECT_EQ(archive.map().place_count(), places);
  EXPECT_EQ(nodes, std::max(0, places - 1));
  if (places > 0) {
    ASSERT_TRUE(header.has_value());
    EXPECT_EQ(header->next_place_id(), static_cast<uint64_t>(places) + 1);
  }
}

grpc::Status Import(topos::v1::Topos::Stub* stub, const std::string& id,
                    const std::vector<MapArchiveChunk>& chunks, topos::v1::Map* out) {
  grpc::ClientContext context;
  auto writer = stub->ImportMap(&context, out);
  topos::v1::ImportMapRequest target;
  target.mutable_target()->set_map_id(id);
  writer->Write(target);
  for (const auto& chunk : chunks) {
    topos::v1::ImportMapRequest request;
    *request.mutable_chunk() = chunk;
    if (!writer->Write(request)) break;
  }
  writer->WritesDone();
  return writer->Finish();
}

class ExportSnapshotTest : public LoopbackServerTest {};

TEST_F(ExportSnapshotTest, AStalledExportDoesNotHoldUpALearn) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "big");
  const uint64_t fp = map.descriptor_fingerprint();
  // 12 places of 40 frames: the archive is over 1 MiB, so more than one data
  // chunk, and a client that does not read leaves the server's write of
  // the first data chunk waiting on HTTP/2 flow control.
  SessionResult built = RunSession(stub_.get(), OpenFor(map.name(), "robot-a"),
                                   SyntheticRun({0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}, 40, 6, fp));
  ASSERT_TRUE(built.status.ok()) << built.status.error_message();
  const int places_before = built.Count(NavigateEvent::kPlaceLearned);
  ASSERT_GE(places_before, 10);

  grpc::ClientContext export_context;
  export_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  topos::v1::ExportMapRequest request;
  request.set_name(map.name());
  auto reader = stub_->ExportMap(&export_context, request);
  MapArchiveChunk header;
  // The header is sent after the snapshot is taken.
  ASSERT_TRUE(reader->Read(&header));
  ASSERT_TRUE(header.has_header());
  EXPECT_EQ(header.header().map().place_count(), places_before);

  // The exporter now reads nothing. Another robot learns a new place.
  SessionResult learn =
      RunSession(stub_.get(), OpenFor(map.name(), "robot-b"), SyntheticRun({40}, 20, 0, fp, 10000));
  ASSERT_TRUE(learn.status.ok()) << learn.status.error_message();
  EXPECT_EQ(learn.Count(NavigateEvent::kPlaceLearned), 1);

  // The export, read at last, is the map as it was when it started.
  std::vector<MapArchiveChunk> chunks = {header};
  absl::StatusOr<MapArchive> archive = ReadArchive(reader.get(), &chunks);
  ASSERT_TRUE(archive.ok()) << archive.status();
  EXPECT_GE(chunks.size(), 4u) << "header, two or more data chunks, trailer";
  EXPECT_EQ(archive->map().place_count(), places_before);
  ExpectConsistent(*archive);
  topos::v1::Map copy;
  const grpc::Status imported = Import(stub_.get(), "big-copy", chunks, &copy);
  ASSERT_TRUE(imported.ok()) << imported.error_message();
  EXPECT_EQ(copy.place_count(), places_before);
}

TEST_F(ExportSnapshotTest, ExportsDuringLearningAreCompleteMapStates) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "busy");
  const uint64_t fp = map.descriptor_fingerprint();
  std::atomic<bool> robot_done{false};
  SessionResult run;
  std::thread robot([&] {
    run = RunSession(stub_.get(), OpenFor(map.name(), "robot-c"),
                     SyntheticRun({0, 1, 2, 3, 4, 5, 6, 7}, 20, 6, fp));
    robot_done = true;
  });
  std::vector<MapArchive> archives;
  std::vector<std::vector<MapArchiveChunk>> all_chunks;
  while (!robot_done || archives.size() < 3) {
    std::vector<MapArchiveChunk> chunks;
    absl::StatusOr<MapArchive> archive = Export(stub_.get(), map.name(), &chunks);
    ASSERT_TRUE(archive.ok()) << archive.status();
    archives.push_back(*std::move(archive));
    all_chunks.push_back(std::move(chunks));
  }
  robot.join();
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  for (size_t i = 0; i < archives.size(); ++i) {
    SCOPED_TRACE(::testing::Message() << "export " << i << " of " << archives.size() << ", "
                                      << archives[i].map().place_count() << " places");
    ExpectConsistent(archives[i]);
  }
  // One archive taken while the robot was learning loads as a map.
  const size_t middle = archives.size() / 2;
  topos::v1::Map copy;
  const grpc::Status imported = Import(stub_.get(), "busy-copy", all_chunks[middle], &copy);
  ASSERT_TRUE(imported.ok()) << imported.error_message();
  EXPECT_EQ(copy.place_count(), archives[middle].map().place_count());
}

}  // namespace
}  // namespace topos::testing
