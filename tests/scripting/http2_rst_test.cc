// RST_STREAM with NO_ERROR in the middle of a place, at the HTTP/2 level —
// hand-written frames (a reset alone) and Node's http2 stream.close (an
// END_STREAM, then the reset) — against a real topos-server process: the
// place stays open for the resume, and the map holds exactly the places the
// robots were told of (tests/scripting/http2_rst_no_error.mjs,
// RELIABILITY.md §13.6). Skips visibly when node or
// tests/scripting/node_modules is missing.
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

TEST(Http2RstTest, AResetWithNoErrorKeepsTheOpenPlaceForTheResume) {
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
  if (absl::IsNotFound(server.status())) GTEST_SKIP() << "topos-server is not built";
  ASSERT_TRUE(server.ok()) << server.status();
  std::string output;
  const int exit_code = RunShellCommand("node " + (scripts / "http2_rst_no_error.mjs").string() +
                                            " " + (*server)->target() + " " +
                                            (fs::path(TOPOS_SOURCE_DIR) / "proto").string() + " 8",
                                        &output);
  EXPECT_EQ(exit_code, 0) << output;
  EXPECT_NE(output.find("cut 0 of 8"), std::string::npos) << output;
  std::printf("%s", output.c_str());
}

}  // namespace
}  // namespace topos::testing
