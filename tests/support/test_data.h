// Helpers shared by the test suites: where the evaluation data is, how to
// skip visibly without it, scratch directories.
#ifndef TOPOS_TESTS_SUPPORT_TEST_DATA_H_
#define TOPOS_TESTS_SUPPORT_TEST_DATA_H_

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace topos::testing {

// The folder of ../shared/data (or $TOPOS_DATA_DIR), if it exists.
std::optional<std::filesystem::path> DataDir();

// The GardensPointWalking folder, if present.
std::optional<std::filesystem::path> GardensPointDir();

// Sorted image files (jpg/jpeg/png) of a folder.
std::vector<std::filesystem::path> ListImages(const std::filesystem::path& dir);

// A fresh directory under the system temp dir, removed by the destructor.
class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace topos::testing

// Skips the current test, with a visible reason, when the GardensPoint data
// is absent. Defines `gp_dir` (a std::filesystem::path) in the enclosing scope.
#define TOPOS_REQUIRE_GARDENS_POINT(gp_dir)                                   \
  auto gp_dir##_opt = ::topos::testing::GardensPointDir();                   \
  if (!gp_dir##_opt) {                                                        \
    GTEST_SKIP() << "../shared/data/GardensPointWalking is absent; skipping"; \
  }                                                                           \
  const std::filesystem::path gp_dir = *gp_dir##_opt

#endif  // TOPOS_TESTS_SUPPORT_TEST_DATA_H_
