// A real ToposServer for tests: on 127.0.0.1, over a real RocksDB in a
// scratch directory, reached through a real gRPC channel.
#ifndef TOPOS_TESTS_SUPPORT_LOOPBACK_SERVER_H_
#define TOPOS_TESTS_SUPPORT_LOOPBACK_SERVER_H_

#include <memory>
#include <string>

#include "gtest/gtest.h"
#include "server/server_options.h"
#include "server/topos_server.h"
#include "tests/support/test_data.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::testing {

// Options for a server on 127.0.0.1:0 storing in `data_dir`, with a 1 MiB
// message limit (so oversized messages are cheap to make), 2 workers and a
// checkpoint every 4 frames.
server::ServerOptions LoopbackOptions(const std::string& data_dir);

// A stub on 127.0.0.1:`port` that may send messages of up to 8 MiB.
std::unique_ptr<topos::v1::Topos::Stub> Connect(int port);

// A fixture whose SetUp starts a server with LoopbackOptions(data_dir()) and
// connects stub_ to it. A test that needs other options overrides SetUp and
// calls StartServer; one that adds to the set-up calls
// ASSERT_NO_FATAL_FAILURE(LoopbackServerTest::SetUp()) first.
class LoopbackServerTest : public ::testing::Test {
 protected:
  void SetUp() override { StartServer(LoopbackOptions(data_dir())); }

  // Starts server_ with `options` and connects stub_; a failure to start
  // fails the test.
  void StartServer(const server::ServerOptions& options);
  // The server's data directory, inside dir_.
  std::string data_dir() const { return (dir_.path() / "db").string(); }

  ScratchDir dir_;
  std::unique_ptr<server::ToposServer> server_;
  std::unique_ptr<topos::v1::Topos::Stub> stub_;
};

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_LOOPBACK_SERVER_H_
