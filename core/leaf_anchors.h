// LeafAnchors: the place tree's anchor means (one d-float row per leaf) and the
// distance row SLINK needs when a leaf is added, computed without reading
// every anchor.
//
// Storage: rows live in chunks of at most kChunkLeaves leaves, so adding a
// leaf moves at most one chunk's rows (a flat vector would copy all N·d
// floats, 240 MB at 100 000 places, whenever it grew); a chunk's capacity
// doubles up to kChunkLeaves rows, so small memories stay small. anchor(i) is
// one contiguous row.
//
// Sketch: beside every row, kSketchSize floats that give a lower bound on the
// Euclidean distance between two rows. With the d coordinates cut into
// kSketchBlocks contiguous blocks B_j and P the orthogonal projection onto the
// block indicators,
//   u_j(x) = Σ_{i∈B_j} x_i / sqrt|B_j|,   r(x) = ‖(I - P) x‖  (the residual),
//   ‖x - y‖² = ‖P(x - y)‖² + ‖(I - P)(x - y)‖² >= Σ_j (u_j(x) - u_j(y))² + (r(x) - r(y))².
// Descriptors are smooth along their cells, so the bound is close: on the
// memory benchmark's maps it is within a few percent of the distance.
//
// SlinkDistanceRow (why it is exact): inserting point x into a single-linkage
// hierarchy whose largest finite merge height is H, with nearest-neighbour
// distance δ, depends on a distance d_i only through the comparisons d_i <= h
// for heights h < H (below H the old points are in several clusters), and on
// min_i d_i (at and above H they are one cluster, which x joins at δ). So for
// T = max(H, U) with U >= δ the distance of some point computed exactly, every
// point with d_i > T may be given any value >= T instead: the partitions at
// every height, hence SLINK's pointer representation and its heights (which
// are old heights or exact distances < T, or δ), are unchanged. The row gives
// such points their lower bound (> T) and every other point its exact
// distance, computed with the same float expression as an exhaustive row
// (tests/core/leaf_anchors_test.cc checks bit equality of both and of the
// resulting hierarchies). The skip test keeps a margin for float rounding of
// the bound and of the exact distance (see kRelativeMargin).
//
// Cost per row: N·kSketchSize floats of sketch (19 MB at 100 000 leaves)
// plus d floats per exactly computed leaf; on maps where H is small against
// typical distances (many places, dense coverage) that is a few hundred
// leaves. On a map with one huge gap between its two halves H is large and
// most distances are computed exactly — still correct, as slow as before.
//
// Memory: (d + kSketchSize) floats per leaf.
//
// A plain value type: copyable (a copy's last chunk may reallocate once when
// it grows). Not synchronised; const methods may run concurrently.
#ifndef TOPOS_CORE_LEAF_ANCHORS_H_
#define TOPOS_CORE_LEAF_ANCHORS_H_

#include <cstddef>
#include <span>
#include <vector>

namespace topos {

class LeafAnchors {
 public:
  static constexpr int kChunkLeaves = 1024;
  // 47 block sums and the residual norm: 48 floats, three 64-byte lines.
  static constexpr int kSketchBlocks = 47;
  static constexpr int kSketchSize = kSketchBlocks + 1;

  // `dimension` > 0 (CHECK-ed).
  explicit LeafAnchors(int dimension);

  int dimension() const { return dimension_; }
  int size() const { return size_; }

  // Appends a row (dimension() values; CHECK-ed).
  void Add(std::span<const float> anchor);
  std::span<const float> anchor(int leaf) const;

  // Exact Euclidean distance between leaf's anchor and x, as
  // sqrt(double(Σ (a_i - x_i)²)), the sum in float in coordinate order —
  // bit-identical to the exhaustive Eigen expression PlaceTree used before.
  double Distance(int leaf, std::span<const float> x) const;

  // The distance row for SlinkHierarchy::Insert of x (see above):
  // out[i] = Distance(i, x) when it can matter, else a lower bound > T.
  // `max_finite_height` is the hierarchy's largest finite merge height (0
  // with fewer than two points). Returns how many distances were exact.
  int SlinkDistanceRow(std::span<const float> x, double max_finite_height,
                       std::vector<double>* out) const;

  // Lower bound on Distance(leaf, x) (without the rounding margin); tests.
  double LowerBound(int leaf, std::span<const float> x) const;

  size_t MemoryBytes() const;

 private:
  using Sketch = std::vector<float>;  // kSketchSize values
  Sketch SketchOf(std::span<const float> x) const;
  const float* SketchRow(int leaf) const;

  int dimension_;
  int size_ = 0;
  std::vector<int> block_start_;  // kSketchBlocks + 1 offsets into a row
  // Chunk c holds leaves [c·kChunkLeaves, (c+1)·kChunkLeaves).
  std::vector<std::vector<float>> rows_;      // kChunkLeaves · d capacity each
  std::vector<std::vector<float>> sketches_;  // kChunkLeaves · kSketchSize each
  float max_abs_sketch_ = 0.0f;               // over every stored sketch value
};

}  // namespace topos

#endif  // TOPOS_CORE_LEAF_ANCHORS_H_
