#include "core/place_tree.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace topos {

PlaceTree::PlaceTree(int dimension) : dimension_(dimension), anchors_(std::max(dimension, 1)) {
  if (dimension <= 0) {
    std::fprintf(stderr, "PlaceTree: dimension %d must be > 0\n", dimension);
    std::abort();
  }
}

bool PlaceTree::Before(int a, int b) const {
  const double ha = height(a);
  const double hb = height(b);
  return ha < hb || (ha == hb && a < b);
}

std::vector<int> PlaceTree::AddLeaf(std::span<const float> anchor) {
  if (static_cast<int>(anchor.size()) != dimension_) {
    std::fprintf(stderr, "PlaceTree::AddLeaf: anchor has %zu values, want %d\n", anchor.size(),
                 dimension_);
    std::abort();
  }
  const int n = leaf_count();
  std::vector<double>& distances = scratch_.distances;
  std::vector<SlinkHierarchy::Rewired>& rewired = scratch_.rewired;
  last_exact_distances_ = anchors_.SlinkDistanceRow(anchor, slink_.max_finite_height(), &distances);
  rewired.clear();
  slink_.InsertInPlace(distances, &rewired);
  anchors_.Add(anchor);
  led_by_.emplace_back();

  // Take the rewired keys out of their old leaders' lists, one pass per list
  // (a leader may lose many keys at once). The previous last leaf pointed to
  // itself and was in no list.
  const std::vector<int>& pointer = slink_.pointer();
  std::sort(rewired.begin(), rewired.end(), [](const auto& a, const auto& b) {
    return a.old_pointer < b.old_pointer || (a.old_pointer == b.old_pointer && a.point < b.point);
  });
  for (size_t i = 0; i < rewired.size(); ++i) {
    const int old_leader = rewired[i].old_pointer;
    if (old_leader == rewired[i].point) continue;
    if (i > 0 && rewired[i - 1].old_pointer == old_leader) continue;
    std::vector<int>& list = led_by_[old_leader];
    list.erase(std::remove_if(list.begin(), list.end(), [&](int k) { return pointer[k] == n; }),
               list.end());
  }
  std::vector<int> changed;
  changed.reserve(rewired.size());
  for (const SlinkHierarchy::Rewired& r : rewired) changed.push_back(r.point);
  std::sort(changed.begin(), changed.end(), [this](int a, int b) { return Before(a, b); });
  led_by_[n] = changed;
  return changed;
}

size_t PlaceTree::MemoryBytes() const {
  size_t bytes = anchors_.MemoryBytes() + slink_.pointer().capacity() * sizeof(int) +
                 slink_.height().capacity() * sizeof(double) +
                 scratch_.distances.capacity() * sizeof(double) +
                 scratch_.rewired.capacity() * sizeof(SlinkHierarchy::Rewired);
  for (const std::vector<int>& list : led_by_)
    bytes += sizeof(list) + list.capacity() * sizeof(int);
  return bytes;
}

TreeNode PlaceTree::root() const {
  const int n = leaf_count();
  if (n == 1) return TreeNode::Leaf(0);
  return TreeNode::Internal(led_by_[n - 1].back());
}

size_t PlaceTree::PositionInLeader(int key) const {
  const std::vector<int>& list = led_by_[pointer(key)];
  const auto it = std::lower_bound(list.begin(), list.end(), key,
                                   [this](int a, int b) { return Before(a, b); });
  return static_cast<size_t>(it - list.begin());
}

TreeNode PlaceTree::LeftChild(int key) const {
  const std::vector<int>& own = led_by_[key];
  return own.empty() ? TreeNode::Leaf(key) : TreeNode::Internal(own.back());
}

std::pair<TreeNode, TreeNode> PlaceTree::Children(int key) const {
  const TreeNode left = LeftChild(key);
  const int leader = pointer(key);
  const size_t position = PositionInLeader(key);
  const TreeNode right =
      position == 0 ? TreeNode::Leaf(leader) : TreeNode::Internal(led_by_[leader][position - 1]);
  return {left, right};
}

std::optional<int> PlaceTree::Parent(TreeNode node) const {
  const int last = leaf_count() - 1;
  if (node.is_leaf) {
    const std::vector<int>& own = led_by_[node.index];
    if (!own.empty()) return own.front();
    if (node.index < last) return node.index;
    return std::nullopt;
  }
  const int leader = pointer(node.index);
  const std::vector<int>& list = led_by_[leader];
  const size_t position = PositionInLeader(node.index);
  if (position + 1 < list.size()) return list[position + 1];
  if (leader < last) return leader;
  return std::nullopt;
}

std::vector<int> PlaceTree::PathToRoot(int leaf) const {
  std::vector<int> path;
  std::optional<int> up = Parent(TreeNode::Leaf(leaf));
  while (up.has_value()) {
    path.push_back(*up);
    up = Parent(TreeNode::Internal(*up));
  }
  return path;
}

std::vector<int> PlaceTree::BottomUpOrder() const {
  std::vector<int> order(internal_count());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [this](int a, int b) { return Before(a, b); });
  return order;
}

void PlaceTree::RebuildLeaderLists() {
  const int n = leaf_count();
  led_by_.assign(n, {});
  for (int k : BottomUpOrder()) led_by_[pointer(k)].push_back(k);
}

absl::StatusOr<PlaceTree> PlaceTree::FromArrays(int dimension, std::vector<float> anchors,
                                                std::vector<int> pointer,
                                                std::vector<double> height) {
  if (dimension <= 0) return absl::InvalidArgumentError("dimension must be > 0");
  if (anchors.size() != pointer.size() * static_cast<size_t>(dimension)) {
    return absl::InvalidArgumentError(absl::StrCat("anchors: ", anchors.size(), " values for ",
                                                   pointer.size(), " leaves of dimension ",
                                                   dimension));
  }
  for (float v : anchors) {
    if (!std::isfinite(v)) return absl::InvalidArgumentError("anchors: non-finite value");
  }
  absl::StatusOr<SlinkHierarchy> slink =
      SlinkHierarchy::FromArrays(std::move(pointer), std::move(height));
  if (!slink.ok()) return slink.status();
  PlaceTree tree(dimension);
  tree.slink_ = *std::move(slink);
  for (size_t leaf = 0; leaf < tree.slink_.pointer().size(); ++leaf) {
    tree.anchors_.Add(std::span<const float>(anchors).subspan(leaf * dimension, dimension));
  }
  tree.RebuildLeaderLists();
  return tree;
}

}  // namespace topos
