// A grpc-js client's call.cancel() (RST_STREAM CANCEL from another HTTP/2
// stack) in the middle of a place, against a real topos-server process:
// the place stays open for the resume (tests/scripting/grpcjs_cancel.mjs).
// Before the half-close probe (server/navigate_reactor.h) 9 of 17 such
// cancels closed and learned the place. Skips visibly when node or
// tests/scripting/node_modules is missing.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "gtest/gtest.h"
#include "tests/scripting/server_process.h"
#include "tests/support/shell_command.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

namespace fs = std::filesystem;

TEST(GrpcJsCancelTest, ACancelledStreamKeepsTheOpenPlaceForTheResume) {
  const fs::path scripts = fs::path(TOPOS_SOURCE_DIR) / "tests" / "scripting";
  std::string ignored;
  if (RunShellCommand("node --version", &ignored) != 0) GTEST_SKIP() << "node is not installed";
  if (!fs::exists(scripts / "node_modules" / "@grpc" / "proto-loader")) {
    GTEST_SKIP() << (scripts / "node_modules").string()
                 << " is missing; run scripts/install_node_deps.sh";
  }
  ScratchDir dir;
  auto server = ServerProcess::Start(ServerBinaryPath(), (dir.path() / "db").string(),
                                     {"--worker-threads", "2"});
  ASSERT_TRUE(server.ok()) << server.status();
  std::string output;
  const int exit_code = RunShellCommand("node " + (scripts / "grpcjs_cancel.mjs").string() + " " +
                                            (*server)->target() + " " +
                                            (fs::path(TOPOS_SOURCE_DIR) / "proto").string() + " 12",
                                        &output);
  EXPECT_EQ(exit_code, 0) << output;
  EXPECT_NE(output.find("cut 0 of 12"), std::string::npos) << output;
  std::printf("%s", output.c_str());
}

}  // namespace
}  // namespace topos::testing
