// PlaceTree::AddLeaf's contract that PlaceMemory's learn path relies on: the
// returned ancestors chain bottom-up, each one's children being its LeftChild
// and the ancestor below it (the new leaf at the bottom).
#include <random>
#include <vector>

#include "core/place_tree.h"
#include "gtest/gtest.h"

namespace topos {
namespace {

void ExpectChainedAncestors(const std::vector<std::vector<float>>& points) {
  PlaceTree tree(static_cast<int>(points[0].size()));
  for (size_t n = 0; n < points.size(); ++n) {
    const std::vector<int> changed = tree.AddLeaf(points[n]);
    for (size_t j = 0; j < changed.size(); ++j) {
      const auto [left, right] = tree.Children(changed[j]);
      ASSERT_EQ(tree.LeftChild(changed[j]), left) << "leaf " << n << " step " << j;
      const TreeNode below =
          j == 0 ? TreeNode::Leaf(static_cast<int>(n)) : TreeNode::Internal(changed[j - 1]);
      ASSERT_EQ(right, below) << "leaf " << n << " step " << j;
    }
    // And they are exactly the new leaf's path to the root.
    ASSERT_EQ(tree.PathToRoot(static_cast<int>(n)), changed) << "leaf " << n;
  }
}

TEST(PlaceTreeGrowthTest, AncestorsChainThroughTheRightChild) {
  std::mt19937 rng(8);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<std::vector<float>> points;
  for (int i = 0; i < 300; ++i) {
    std::vector<float> x(5);
    for (float& v : x) v = g(rng);
    points.push_back(x);
  }
  ExpectChainedAncestors(points);
}

TEST(PlaceTreeGrowthTest, AncestorsChainWithTiesAndDuplicates) {
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> cell(0, 3);
  std::vector<std::vector<float>> points;
  for (int i = 0; i < 200; ++i) {
    points.push_back({static_cast<float>(cell(rng)), static_cast<float>(cell(rng))});
  }
  ExpectChainedAncestors(points);
}

}  // namespace
}  // namespace topos
