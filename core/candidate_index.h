// CandidateIndex: flat candidate search over the learned places' means, used
// by the place memory when it is too large for the thesis's root-to-leaf walk
// (see PlaceMemoryOptions::exact_walk_max_places).
//
// The walk compares Pearson correlations; for standardised vectors
// z = (x - mean(x)) / ‖x - mean(x)‖, ρ(a, b) = 1 - ‖z_a - z_b‖² / 2, so ranking
// places by Σ_j w_j ρ(query_j, place) is ranking by Σ_j w_j ‖z_j - z_place‖².
// The index keeps every place's z projected to `projection_dimension`
// dimensions by a fixed Gaussian random matrix (Johnson–Lindenstrauss: squared
// distances are preserved within a relative error of about
// sqrt(2 / projection_dimension)), scans them all (N·k floats, contiguous)
// and returns the best candidates, which the caller re-ranks exactly and
// confirms with the tree. It is approximate: a true best place whose projected
// distance is not among the top `count` is missed.
//
// Deterministic (fixed seed). A plain value type; not synchronised.
#ifndef TOPOS_CORE_CANDIDATE_INDEX_H_
#define TOPOS_CORE_CANDIDATE_INDEX_H_

#include <span>
#include <vector>

namespace topos {

// (x - mean(x)) / ‖x - mean(x)‖ in double; all zeros for a constant vector.
std::vector<double> StandardizeForCorrelation(std::span<const float> x);

// Pearson correlation of two standardised vectors (their dot product).
double CorrelationOfStandardized(std::span<const double> a, std::span<const double> b);

class CandidateIndex {
 public:
  // dimension > 0 and projection_dimension > 0 (CHECK-ed).
  CandidateIndex(int dimension, int projection_dimension);

  int size() const { return size_; }
  int projection_dimension() const { return projection_dimension_; }

  // Appends the next leaf (index size()) with this mean (dimension values).
  void Add(std::span<const float> mean);
  // Replaces leaf's mean (the place grew).
  void Update(int leaf, std::span<const float> mean);

  // The up to `count` leaves with the smallest Σ_j weights[j] ‖P z_j - P z_leaf‖²
  // for the standardised query vectors `queries` (each `dimension` long),
  // best first, ties by leaf index.
  std::vector<int> Nearest(const std::vector<std::vector<double>>& queries,
                           std::span<const double> weights, int count) const;

  // Bytes held (projection matrix and projected means).
  size_t MemoryBytes() const;

 private:
  std::vector<float> Project(std::span<const double> standardized) const;

  int dimension_;
  int projection_dimension_;
  int size_ = 0;
  std::vector<double> projection_;  // projection_dimension x dimension, row-major
  std::vector<float> projected_;    // size_ x projection_dimension, leaf-major
};

}  // namespace topos

#endif  // TOPOS_CORE_CANDIDATE_INDEX_H_
