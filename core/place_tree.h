// PlaceTree: the place memory's hierarchy (thesis §3.3) — an incrementally
// maintained single-linkage (SLINK) tree whose leaves are the learned places,
// seen as a binary tree with stable node keys.
//
// Leaves are numbered 0..n-1 in learning order. The tree is stored as SLINK's
// pointer representation (core/slink.h) over the leaves' *anchor* means (the
// mean descriptor each place had when it was learned), with the Euclidean
// distance on the 600 values (as the original code; the thesis's squared
// distance gives the same topology). Internal node k (0 <= k <= n-2) is the
// merge at height λ(k) where the cluster whose highest-indexed leaf is k joins
// the cluster of leaf π(k). That key is stable: inserting a leaf changes
// exactly the nodes that gain it as a member, i.e. the nodes k with π(k) = new
// leaf, which are the new leaf's ancestors — and every other node keeps its key
// and its member set. AddLeaf() returns that set, so callers refresh (means,
// SVMs) and persist only those nodes.
//
// The topology follows the anchor means and is never rebuilt when a place grows
// (SLINK cannot move a point); the place memory refreshes node *means* and
// models along the grown leaf's path instead.
//
// Costs: AddLeaf is O(n) (SLINK, and the distance row's lower-bound scan of
// 48 floats per leaf, core/leaf_anchors.h) + O(d) per leaf whose exact
// distance can change the hierarchy + O(depth log) for the per-leader lists;
// navigation (Children, Parent) is O(log) per step. The hierarchy is exactly
// the one exhaustive distances give (bit-identical heights).
// Memory: d + 48 floats per leaf plus O(1) ints/doubles per node.
//
// A plain value type; not synchronised (readers may share a const instance).
#ifndef TOPOS_CORE_PLACE_TREE_H_
#define TOPOS_CORE_PLACE_TREE_H_

#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "core/leaf_anchors.h"
#include "core/slink.h"

namespace topos {

// A node of the place tree: a leaf (a learned place, by learning index) or
// an internal node (by SLINK key).
struct TreeNode {
  bool is_leaf = true;
  int index = 0;

  static TreeNode Leaf(int i) { return {true, i}; }
  static TreeNode Internal(int k) { return {false, k}; }
  bool operator==(const TreeNode&) const = default;
};

class PlaceTree {
 public:
  // `dimension`: descriptor length of the anchors (> 0).
  explicit PlaceTree(int dimension);

  int dimension() const { return dimension_; }
  int leaf_count() const { return slink_.size(); }
  int internal_count() const { return leaf_count() > 0 ? leaf_count() - 1 : 0; }

  // Adds a leaf with this anchor (dimension() finite values; CHECK-ed, the
  // caller validates) and returns the keys of the internal nodes that changed
  // (the new leaf's ancestors), bottom-up (ascending height). For the
  // returned `changed`, the children of changed[j] are {LeftChild(changed[j]),
  // changed[j - 1]} (the new leaf for j = 0): the new leaf leads exactly them.
  std::vector<int> AddLeaf(std::span<const float> anchor);

  // Root node; a leaf when there is exactly one place. Requires leaf_count() > 0.
  TreeNode root() const;
  // The two children of internal node `key`: {the cluster led by leaf key,
  // the cluster of leaf π(key)} just below height(key).
  std::pair<TreeNode, TreeNode> Children(int key) const;
  // Children(key).first, without the search for the second.
  TreeNode LeftChild(int key) const;
  // The internal node directly above `node`, or nullopt for the root.
  std::optional<int> Parent(TreeNode node) const;
  // Internal keys from leaf's parent up to the root.
  std::vector<int> PathToRoot(int leaf) const;
  // All internal keys ordered so that children come before parents
  // (ascending height, ties by key).
  std::vector<int> BottomUpOrder() const;

  double height(int key) const { return slink_.height()[key]; }
  int pointer(int key) const { return slink_.pointer()[key]; }
  const SlinkHierarchy& slink() const { return slink_; }
  std::span<const float> anchor(int leaf) const { return anchors_.anchor(leaf); }
  // How many exact anchor distances the last AddLeaf computed (the rest of
  // its row were lower bounds; see LeafAnchors::SlinkDistanceRow).
  int last_exact_distances() const { return last_exact_distances_; }
  // Bytes held by the anchors, their sketches, the SLINK arrays, the leader
  // lists and AddLeaf's scratch.
  size_t MemoryBytes() const;

  // Rebuilds a tree from saved state: `anchors` holds leaf_count * dimension
  // values, leaf-major. INVALID_ARGUMENT for inconsistent arrays (see
  // SlinkHierarchy::FromArrays) or a wrong anchor size.
  static absl::StatusOr<PlaceTree> FromArrays(int dimension, std::vector<float> anchors,
                                              std::vector<int> pointer, std::vector<double> height);

 private:
  // Orders internal keys by (height, key).
  bool Before(int a, int b) const;
  // Position of `key` in led_by_[pointer(key)].
  size_t PositionInLeader(int key) const;
  void RebuildLeaderLists();

  int dimension_;
  SlinkHierarchy slink_;
  LeafAnchors anchors_;
  // AddLeaf's O(n) buffers, kept between calls so a learn does not fault in
  // fresh pages; not state (a copy starts with empty ones).
  struct Scratch {
    Scratch() = default;
    Scratch(const Scratch&) {}
    Scratch& operator=(const Scratch&) { return *this; }
    Scratch(Scratch&&) = default;
    Scratch& operator=(Scratch&&) = default;
    std::vector<double> distances;
    std::vector<SlinkHierarchy::Rewired> rewired;
  };
  Scratch scratch_;
  int last_exact_distances_ = 0;
  // led_by_[p]: the internal keys k with π(k) = p, sorted by Before().
  std::vector<std::vector<int>> led_by_;
};

}  // namespace topos

#endif  // TOPOS_CORE_PLACE_TREE_H_
