// SyntheticMap: a synthetic fleet map of N learned places for the place
// memory's benchmarks at scale (bench/benchmarks/memory_benchmark.cc) and
// the cold-start tool (bench/coldstart_main.cc).
//
// N places spread uniformly over a 2-D area (z in [-1, 1]²). A place's mean
// descriptor is a common positive log-like profile (10 + 3 sin(0.05 i)) plus
// an isometric linear embedding of its position (two orthonormal directions
// of `length` values, scaled so each coordinate moves by at most about ±3);
// its frames vary around that mean along 3 fixed directions (sd 0.085 per
// value in total, like viewpoint changes) plus isotropic noise (sd 0.01),
// re-centred so the frames' mean is the place mean.
//
// Because the embedding is isometric, the Euclidean distances between place
// means equal (up to float rounding) the 2-D distances between positions, so
// Hierarchy() gets the exact single-linkage hierarchy from Kruskal's MST over
// the 2-D neighbour pairs (a grid of about one place per cell, pairs within 3
// cells; it checks that every MST edge is shorter than that reach, which
// makes the MST exact), in O(N log N) instead of SLINK's O(N² d), for
// PlaceMemory::BulkLearn.
//
// Thread-safety: a plain value; const methods are safe to call concurrently.
#ifndef TOPOS_BENCH_LIB_SYNTHETIC_MAP_H_
#define TOPOS_BENCH_LIB_SYNTHETIC_MAP_H_

#include <array>
#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "core/detected_place.h"
#include "core/place_memory.h"
#include "core/slink.h"

namespace topos::bench {

class SyntheticMap {
 public:
  // `count` places of `length`-value descriptors; the same arguments give
  // the same map.
  SyntheticMap(int count, int length);

  int size() const { return static_cast<int>(positions_.size()); }
  int length() const { return length_; }

  // `frames` frames of place `place` (frame ids place * 1000 + k), one
  // subplace of all of them; `seed` draws their variation.
  DetectedPlace Frames(int place, int frames, uint32_t seed) const;

  // The exact single-linkage hierarchy of the place means, in place order.
  absl::StatusOr<SlinkHierarchy> Hierarchy() const;

 private:
  std::vector<double> Mean(int place) const;
  double Distance(int a, int b) const;

  int length_;
  double embedding_scale_;
  std::vector<std::array<float, 2>> positions_;
  std::vector<double> profile_;
  std::array<Eigen::VectorXd, 2> axes_;
  std::vector<std::vector<double>> modes_;
};

// A memory of every place of `map` (`frames_per_place` frames each, place i
// drawn with seed 1000003 i + 1) learned with BulkLearn under `options`
// (descriptor_length must be map.length()), robot id "bench".
absl::StatusOr<PlaceMemory> BuildSyntheticMemory(const SyntheticMap& map,
                                                 const PlaceMemoryOptions& options,
                                                 int frames_per_place);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_SYNTHETIC_MAP_H_
