// The server driven by a client that knows nothing of its .proto files:
// tests/scripting/reflection_client.mjs (Node, @grpc/grpc-js + server
// reflection) against a real topos-server process. Skips visibly when node
// or tests/scripting/node_modules (scripts/install_node_deps.sh) is missing.
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "tests/scripting/server_process.h"
#include "tests/support/shell_command.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

namespace fs = std::filesystem;

const fs::path kScriptDir = fs::path(TOPOS_SOURCE_DIR) / "tests" / "scripting";

// Small, well-lit, textured JPEGs (two slightly different scenes), so the
// frames are informative and go through decode, descriptor and detection.
void WriteFrames(const fs::path& dir) {
  fs::create_directories(dir);
  for (int i = 0; i < 8; ++i) {
    cv::Mat image(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
    const int scene = i / 4;
    for (int k = 0; k < 12; ++k) {
      const cv::Point centre((k * 37 + scene * 53) % 160, (k * 23 + scene * 71) % 120);
      cv::circle(image, centre, 8 + (k * 5) % 15,
                 cv::Scalar((k * 40 + scene * 90) % 256, (k * 70) % 256, (k * 110 + 30) % 256),
                 cv::FILLED);
    }
    char name[32];
    std::snprintf(name, sizeof(name), "frame-%02d.jpg", i);
    ASSERT_TRUE(cv::imwrite((dir / name).string(), image));
  }
}

TEST(ReflectionScriptTest, NodeClientUsesTheServerByReflectionAlone) {
  std::string ignored;
  if (RunShellCommand("node --version", &ignored) != 0) GTEST_SKIP() << "node is not installed";
  if (!fs::exists(kScriptDir / "node_modules" / "grpc-js-reflection-client")) {
    GTEST_SKIP() << (kScriptDir / "node_modules").string()
                 << " is missing; run scripts/install_node_deps.sh";
  }
  if (access(ServerBinaryPath().c_str(), X_OK) != 0) {
    GTEST_SKIP() << ServerBinaryPath() << " is not built; build the topos-server target";
  }
  ScratchDir dir;
  WriteFrames(dir.path() / "frames");
  auto server = ServerProcess::Start(ServerBinaryPath(), (dir.path() / "db").string(),
                                     {"--worker-threads", "2"});
  ASSERT_TRUE(server.ok()) << server.status();

  std::string output;
  const int exit_code =
      RunShellCommand("node " + (kScriptDir / "reflection_client.mjs").string() + " " +
                          (*server)->target() + " " + (dir.path() / "frames").string(),
                      &output);
  EXPECT_EQ(exit_code, 0) << output;
  for (const std::string line :
       {"ok reflection lists topos.v1.Topos, reflection and health", "ok described topos.v1.Topos",
        "ok CreateMap maps/script-", "ok ListMaps contains maps/script-",
        "ok Navigate 8 frames: 8 frame_result",
        "garbage frame -> frame_error code 3 field frame.encoded_image", "ok Health SERVING",
        "ALL OK"}) {
    EXPECT_NE(output.find(line), std::string::npos) << "missing '" << line << "' in:\n" << output;
  }
  std::printf("%s", output.c_str());

  // The script's own failure path works too: a closed port is a FAIL line
  // and exit code 1, not a hang or a crash.
  (*server)->KillAndWait(SIGKILL);
  std::string refused;
  EXPECT_EQ(RunShellCommand("node " + (kScriptDir / "reflection_client.mjs").string() + " " +
                                (*server)->target() + " " + (dir.path() / "frames").string(),
                            &refused),
            1)
      << refused;
  EXPECT_NE(refused.find("FAIL"), std::string::npos) << refused;
}

}  // namespace
}  // namespace topos::testing
