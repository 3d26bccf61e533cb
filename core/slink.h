// SlinkHierarchy: incremental single-linkage clustering in SLINK's pointer
// representation (Sibson 1973; thesis §3.3–3.4, Fig. 3.6).
//
// Points are numbered 0..n-1 in insertion order. The hierarchy is stored as
// two arrays:
//   π (pointer): for i < n-1, π(i) > i is the largest-indexed point of the
//     first cluster that i joins with a higher-indexed point; π(n-1) = n-1.
//   λ (height):  the single-linkage distance at which that join happens;
//     λ(n-1) = +inf. For i < n-1, λ(i) < λ(π(i)).
// Any pair of arrays with these properties is the pointer representation of
// exactly one dendrogram, which is why FromArrays() can validate a saved
// hierarchy structurally.
//
// Insert() costs O(n) time and O(n) scratch memory; the hierarchy itself is
// O(n). The partition at any height is independent of the insertion order
// (single linkage is order invariant); only the point numbering changes.
//
// Two typos in the thesis pseudocode (Fig. 3.6) are corrected, following
// Sibson's paper: in the first loop's else-branch the update is
// d(π(i)) <- min(d(π(i)), d(i)) (not d(i) <- ...), and in the second loop the
// assignment is π(i) <- n (not λ(i) <- n+1).
//
// A plain value type: copy it freely. Not synchronised.
#ifndef TOPOS_CORE_SLINK_H_
#define TOPOS_CORE_SLINK_H_

#include <span>
#include <vector>

#include "absl/status/statusor.h"

namespace topos {

class SlinkHierarchy {
 public:
  SlinkHierarchy() = default;

  // Appends point n = size(), given its distances to points 0..n-1
  // (distances.size() must equal size(); CHECK-fails otherwise, since that is
  // a programming error). Distances must be finite and >= 0 (also
  // CHECK-ed: callers compute them from validated descriptors).
  void Insert(std::span<const double> distances);

  // A point whose pointer became the newly inserted point, and its pointer
  // before the insertion.
  struct Rewired {
    int point;
    int old_pointer;
  };
  // Insert() without its scratch copy: `distances` (size() values, checked
  // as by Insert) is overwritten. Appends to `rewired` (not cleared) every
  // point whose pointer is now the new point — exactly those whose pointer
  // changed — in no particular order.
  void InsertInPlace(std::span<double> distances, std::vector<Rewired>* rewired);

  int size() const { return static_cast<int>(pointer_.size()); }
  const std::vector<int>& pointer() const { return pointer_; }
  const std::vector<double>& height() const { return height_; }
  // The largest finite λ, i.e. the height at which all points form one
  // cluster (0 with fewer than two points). Maintained by Insert, O(1).
  double max_finite_height() const { return max_finite_height_; }

  // One agglomeration step. Cluster ids: 0..n-1 are the leaves, n+k is the
  // cluster created by the k-th merge. `left` is the cluster containing the
  // lower-indexed point i, `right` the one containing π(i).
  struct Merge {
    int left;
    int right;
    double height;
    int size;  // number of leaves in the merged cluster
  };

  // The n-1 merges in ascending height, ties broken by the lower point index,
  // as a dendrogram. O(n log n).
  std::vector<Merge> Dendrogram() const;

  // The partition ζ(h): every point's cluster label at height h, where two
  // points share a cluster iff they are joined by merges of height <= h. The
  // label is the largest point index in the cluster (the thesis's
  // representative σ(i, h)). O(n).
  std::vector<int> ClusterLabelsAtHeight(double h) const;

  // Restores a hierarchy from saved arrays. INVALID_ARGUMENT unless the sizes
  // are equal, π(i) ∈ (i, n-1] and λ(i) is finite and >= 0 for i < n-1,
  // π(n-1) = n-1, λ(n-1) = +inf, and λ(i) < λ(π(i)) for i < n-1.
  static absl::StatusOr<SlinkHierarchy> FromArrays(std::vector<int> pointer,
                                                   std::vector<double> height);

 private:
  std::vector<int> pointer_;
  std::vector<double> height_;
  double max_finite_height_ = 0.0;
};

}  // namespace topos

#endif  // TOPOS_CORE_SLINK_H_
