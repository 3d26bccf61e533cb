#include "core/place_tree.h"

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "gtest/gtest.h"

namespace topos {
namespace {

constexpr int kDim = 6;

std::vector<float> RandomPoint(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  std::vector<float> p(kDim);
  for (float& v : p) v = n(rng);
  return p;
}

std::set<int> Members(const PlaceTree& tree, TreeNode node) {
  if (node.is_leaf) return {node.index};
  const auto [a, b] = tree.Children(node.index);
  std::set<int> out = Members(tree, a);
  const std::set<int> right = Members(tree, b);
  out.insert(right.begin(), right.end());
  return out;
}

// Member sets of every internal node, by key.
std::map<int, std::set<int>> AllMembers(const PlaceTree& tree) {
  std::map<int, std::set<int>> out;
  for (int k = 0; k < tree.internal_count(); ++k) out[k] = Members(tree, TreeNode::Internal(k));
  return out;
}

// Member sets of the merges of SlinkHierarchy::Dendrogram (independent code).
std::set<std::set<int>> DendrogramSets(const SlinkHierarchy& slink) {
  const int n = slink.size();
  std::vector<std::set<int>> clusters(n);
  for (int i = 0; i < n; ++i) clusters[i] = {i};
  std::set<std::set<int>> out;
  for (const SlinkHierarchy::Merge& m : slink.Dendrogram()) {
    std::set<int> merged = clusters[m.left];
    merged.insert(clusters[m.right].begin(), clusters[m.right].end());
    clusters.push_back(merged);
    out.insert(merged);
  }
  return out;
}

TEST(PlaceTreeTest, SingleLeafIsRoot) {
  PlaceTree tree(kDim);
  std::mt19937 rng(1);
  EXPECT_TRUE(tree.AddLeaf(RandomPoint(rng)).empty());
  EXPECT_EQ(tree.root(), TreeNode::Leaf(0));
  EXPECT_FALSE(tree.Parent(TreeNode::Leaf(0)).has_value());
}

TEST(PlaceTreeTest, NodesMatchTheDendrogramAndParentsMatchChildren) {
  PlaceTree tree(kDim);
  std::mt19937 rng(2);
  for (int n = 0; n < 40; ++n) {
    tree.AddLeaf(RandomPoint(rng));
    if (tree.leaf_count() < 2) continue;
    std::set<std::set<int>> ours;
    for (const auto& [key, members] : AllMembers(tree)) ours.insert(members);
    ASSERT_EQ(ours, DendrogramSets(tree.slink())) << "after " << tree.leaf_count() << " leaves";
    const TreeNode root = tree.root();
    EXPECT_EQ(Members(tree, root).size(), static_cast<size_t>(tree.leaf_count()));
    EXPECT_FALSE(tree.Parent(root).has_value());
    for (int k = 0; k < tree.internal_count(); ++k) {
      const auto [a, b] = tree.Children(k);
      EXPECT_EQ(tree.Parent(a), k);
      EXPECT_EQ(tree.Parent(b), k);
      // A child is never higher than its parent.
      if (!a.is_leaf) {
        EXPECT_LE(tree.height(a.index), tree.height(k));
      }
      if (!b.is_leaf) {
        EXPECT_LE(tree.height(b.index), tree.height(k));
      }
    }
  }
}

TEST(PlaceTreeTest, AddLeafChangesExactlyTheNewLeafsAncestors) {
  PlaceTree tree(kDim);
  std::mt19937 rng(3);
  for (int n = 0; n < 30; ++n) {
    const std::map<int, std::set<int>> before = AllMembers(tree);
    const std::vector<int> changed = tree.AddLeaf(RandomPoint(rng));
    const int leaf = tree.leaf_count() - 1;
    EXPECT_EQ(changed, tree.PathToRoot(leaf));
    const std::map<int, std::set<int>> after = AllMembers(tree);
    for (const auto& [key, members] : after) {
      const bool is_changed = std::find(changed.begin(), changed.end(), key) != changed.end();
      EXPECT_EQ(is_changed, members.count(leaf) == 1) << "key " << key;
      if (!is_changed) {
        EXPECT_EQ(members, before.at(key)) << "unchanged node " << key << " moved";
      }
    }
    // Bottom-up: heights ascend along the returned path.
    for (size_t i = 1; i < changed.size(); ++i) {
      EXPECT_LE(tree.height(changed[i - 1]), tree.height(changed[i]));
    }
  }
}

TEST(PlaceTreeTest, DuplicatePointsGiveAValidTree) {
  PlaceTree tree(kDim);
  const std::vector<float> p(kDim, 1.0f);
  for (int n = 0; n < 8; ++n) tree.AddLeaf(p);
  std::set<std::set<int>> ours;
  for (const auto& [key, members] : AllMembers(tree)) ours.insert(members);
  EXPECT_EQ(ours.size(), 7u);
  EXPECT_EQ(Members(tree, tree.root()).size(), 8u);
}

TEST(PlaceTreeTest, FromArraysRestoresTheSameTree) {
  PlaceTree tree(kDim);
  std::mt19937 rng(4);
  std::vector<float> anchors;
  for (int n = 0; n < 25; ++n) {
    const std::vector<float> p = RandomPoint(rng);
    anchors.insert(anchors.end(), p.begin(), p.end());
    tree.AddLeaf(p);
  }
  absl::StatusOr<PlaceTree> restored =
      PlaceTree::FromArrays(kDim, anchors, tree.slink().pointer(), tree.slink().height());
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(AllMembers(*restored), AllMembers(tree));
  for (int k = 0; k < tree.internal_count(); ++k) {
    EXPECT_EQ(restored->Children(k), tree.Children(k));
  }
  EXPECT_EQ(restored->BottomUpOrder(), tree.BottomUpOrder());

  std::vector<int> bad_pointer = tree.slink().pointer();
  bad_pointer[3] = 1;  // must point to a higher index
  EXPECT_FALSE(PlaceTree::FromArrays(kDim, anchors, bad_pointer, tree.slink().height()).ok());
  anchors.pop_back();
  EXPECT_FALSE(
      PlaceTree::FromArrays(kDim, anchors, tree.slink().pointer(), tree.slink().height()).ok());
}

}  // namespace
}  // namespace topos
