// ImportMap's memory bound over real loopback gRPC and a real RocksDB: the
// archive bytes that imports not yet committed hold together never pass
// max_import_bytes_in_flight. The import whose chunk would pass it is
// refused with RESOURCE_EXHAUSTED naming the limit, the one holding the bytes
// is not disturbed, and the bytes come back when a call ends (whatever way).
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"
#include "topos/v1/map_archive.pb.h"

namespace topos::testing {
namespace {

using topos::v1::ImportMapRequest;
using topos::v1::MapArchiveChunk;

constexpr int64_t kChunkBytes = 768 << 10;  // under LoopbackOptions' 1 MiB messages
constexpr int64_t kBudget = 2 << 20;

class ImportBudgetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server::ServerOptions options = LoopbackOptions((dir_.path() / "db").string());
    options.limits.max_import_bytes_in_flight = kBudget;
    auto server = server::ToposServer::Start(options);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    stub_ = Connect(server_->port());
  }

  double BufferedBytes() { return server_->metrics().import_buffered_bytes().Value(); }

  // Waits (a hang guard, not a timing assertion) until the server's buffered
  // import bytes equal `bytes`.
  bool AwaitBuffered(double bytes) {
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (BufferedBytes() != bytes) {
      if (std::chrono::steady_clock::now() > give_up) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return true;
  }

  ScratchDir dir_;
  std::unique_ptr<server::ToposServer> server_;
  std::unique_ptr<topos::v1::Topos::Stub> stub_;
};

// An import stream the test drives message by message.
struct OpenImport {
  OpenImport(topos::v1::Topos::Stub* stub, const std::string& id) {
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    writer = stub->ImportMap(&context, &response);
    ImportMapRequest target;
    target.mutable_target()->set_map_id(id);
    ImportMapRequest header;
    header.mutable_chunk()->mutable_header()->set_format_version(1);
    writer->Write(target);
    writer->Write(header);
  }
  bool WriteData(int64_t bytes) {
    ImportMapRequest data;
    data.mutable_chunk()->set_data(std::string(bytes, 'x'));
    return writer->Write(data);
  }
  grpc::Status Close() {
    writer->WritesDone();
    return writer->Finish();
  }

  grpc::ClientContext context;
  topos::v1::Map response;
  std::unique_ptr<grpc::ClientWriter<ImportMapRequest>> writer;
};

TEST_F(ImportBudgetTest, TheImportThatWouldPassTheBudgetIsRefusedAndTheBytesComeBack) {
  // A holds 1.5 MiB of the 2 MiB and waits.
  OpenImport a(stub_.get(), "import-a");
  ASSERT_TRUE(a.WriteData(kChunkBytes));
  ASSERT_TRUE(a.WriteData(kChunkBytes));
  ASSERT_TRUE(AwaitBuffered(2 * kChunkBytes));

  // B's first chunk would make 2.25 MiB.
  OpenImport b(stub_.get(), "import-b");
  b.WriteData(kChunkBytes);
  const grpc::Status refused = b.Close();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  EXPECT_TRUE(absl::StrContains(refused.error_message(), "chunk.data")) << refused.error_message();
  EXPECT_TRUE(absl::StrContains(refused.error_message(), "max_import_bytes_in_flight"))
      << refused.error_message();
  EXPECT_EQ(BufferedBytes(), 2 * kChunkBytes) << "B held nothing, A still holds its bytes";

  // A was not disturbed: its next chunk still fits (2 MiB exactly is allowed
  // only up to the limit; 0.25 MiB more is fine), and its end is its own.
  ASSERT_TRUE(a.WriteData(kBudget - 2 * kChunkBytes));
  ASSERT_TRUE(AwaitBuffered(kBudget));
  const grpc::Status a_status = a.Close();
  EXPECT_EQ(a_status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "no trailer was sent";
  EXPECT_TRUE(absl::StrContains(a_status.error_message(), "chunk.trailer"));
  ASSERT_TRUE(AwaitBuffered(0)) << "an import that ended gives its bytes back";

  // With the bytes back, a real archive imports.
  const topos::v1::Map source = CreateTestMap(stub_.get(), "source");
  SessionResult built =
      RunSession(stub_.get(), OpenFor(source.name(), "robot-a"),
                 SyntheticRun({0, 1, 2}, 20, 6, source.descriptor_fingerprint()));
  ASSERT_TRUE(built.status.ok()) << built.status.error_message();
  grpc::ClientContext export_context;
  topos::v1::ExportMapRequest export_request;
  export_request.set_name(source.name());
  auto reader = stub_->ExportMap(&export_context, export_request);
  std::vector<MapArchiveChunk> chunks;
  for (MapArchiveChunk chunk; reader->Read(&chunk);) chunks.push_back(chunk);
  ASSERT_TRUE(reader->Finish().ok());

  grpc::ClientContext import_context;
  topos::v1::Map copy;
  auto writer = stub_->ImportMap(&import_context, &copy);
  ImportMapRequest target;
  target.mutable_target()->set_map_id("copy");
  ASSERT_TRUE(writer->Write(target));
  for (const MapArchiveChunk& chunk : chunks) {
    ImportMapRequest request;
    *request.mutable_chunk() = chunk;
    ASSERT_TRUE(writer->Write(request));
  }
  writer->WritesDone();
  const grpc::Status imported = writer->Finish();
  ASSERT_TRUE(imported.ok()) << imported.error_message();
  EXPECT_EQ(copy.place_count(), built.Count(topos::v1::NavigateEvent::kPlaceLearned));
  EXPECT_GT(copy.place_count(), 0);
  EXPECT_TRUE(AwaitBuffered(0)) << "a committed import gives its bytes back";
}

// A cancelled import gives its bytes back too.
TEST_F(ImportBudgetTest, ACancelledImportGivesItsBytesBack) {
  {
    OpenImport a(stub_.get(), "import-c");
    ASSERT_TRUE(a.WriteData(kChunkBytes));
    ASSERT_TRUE(AwaitBuffered(kChunkBytes));
    a.context.TryCancel();
    a.writer->Finish().IgnoreError();
  }
  EXPECT_TRUE(AwaitBuffered(0));
}

}  // namespace
}  // namespace topos::testing
