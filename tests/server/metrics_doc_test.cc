// docs/metrics.md names exactly the metric families the server exports.
#include <fstream>
#include <regex>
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
  // The table's first column: | `topos_...` |
  std::set<std::string> documented;
  const std::regex row(R"(\n\| `(topos_[a-z_]+)` \|)");
  const std::string doc = text.str();
  for (std::sregex_iterator it(doc.begin(), doc.end(), row), end; it != end; ++it) {
    documented.insert((*it)[1]);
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
