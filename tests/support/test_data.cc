#include "tests/support/test_data.h"

#include <algorithm>
#include <cstdlib>
#include <random>

namespace topos::testing {

std::optional<std::filesystem::path> DataDir() {
  std::filesystem::path dir = TOPOS_DATA_DIR;
  if (const char* env = std::getenv("TOPOS_DATA_DIR"); env != nullptr && *env) dir = env;
  std::error_code ec;
  if (std::filesystem::is_directory(dir, ec)) return dir;
  return std::nullopt;
}

std::optional<std::filesystem::path> GardensPointDir() {
  auto data = DataDir();
  if (!data) return std::nullopt;
  auto gp = *data / "GardensPointWalking";
  std::error_code ec;
  if (std::filesystem::is_directory(gp / "day_right", ec) &&
      std::filesystem::is_directory(gp / "night_right", ec)) {
    return gp;
  }
  return std::nullopt;
}

std::vector<std::filesystem::path> ListImages(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    auto ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

ScratchDir::ScratchDir() {
  std::random_device rd;
  std::mt19937_64 rng(rd());
  auto base = std::filesystem::temp_directory_path();
  for (;;) {
    path_ = base / ("topos-test-" + std::to_string(rng()));
    if (std::filesystem::create_directory(path_)) break;
  }
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

}  // namespace topos::testing
