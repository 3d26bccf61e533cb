// docs/metrics.md names exactly the metric families the server exports.
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "gtest/gtest.h"
#include "prometheus/registry.h"
#include "server/metrics.h"

namespace topos::server {
namespace {

TEST(MetricsDocTest, TheTableNamesEveryExportedMetricAndNoOther) {
  std::ifstream in(std::string(TOPOS_SOURCE_DIR) + "/docs/metrics.md");
  ASSERT_TRUE(in) << "docs/metrics.md is missing";
  std::stringstream text;
  text << in.rdbuf();
  // The table's first column: | `topos_...` |. Read line by line, not with std::regex:
  // GCC 12 reports maybe-uninitialized inside <regex> in the ASan+UBSan build.
  std::set<std::string> documented;
  const std::string kOpen = "| `topos_";
  for (std::string line; std::getline(text, line);) {
    if (line.rfind(kOpen, 0) != 0) continue;
    const size_t end = line.find("` |", kOpen.size());
    if (end == std::string::npos) continue;
    const std::string name = line.substr(3, end - 3);  // after "| `"
    if (name.find_first_not_of("abcdefghijklmnopqrstuvwxyz_") == std::string::npos) {
      documented.insert(name);
    }
  }

  ServerMetrics metrics("test");
  // Families with labels appear once they have a child.
  metrics.CountFrame("coherent");
  metrics.ObserveRpc("GetMap", "OK", 0.001);
  std::set<std::string> exported;
  for (const auto& family : metrics.registry()->Collect()) exported.insert(family.name);
  EXPECT_EQ(documented, exported);
}

}  // namespace
}  // namespace topos::server
