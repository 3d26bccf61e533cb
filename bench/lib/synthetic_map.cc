// SyntheticMap (bench/lib/synthetic_map.h); the fixture code that was in
// bench/benchmarks/memory_benchmark.cc, with the descriptor length a parameter.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "bench/lib/synthetic_map.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <utility>

namespace topos::bench {

// ±3 per value at |z| = 1: 52 ≈ 3 · sqrt(300) at 600 values (the scale the
// 600-value benchmarks always used), growing with sqrt(length).
SyntheticMap::SyntheticMap(int count, int length)
    : length_(length),
      embedding_scale_(52.0 * std::sqrt(length / 600.0)),
      positions_(count) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (auto& p : positions_) p = {u(rng), u(rng)};
  profile_.resize(length_);
  for (int i = 0; i < length_; ++i) profile_[i] = 10.0 + 3.0 * std::sin(0.05 * i);
  // Two orthonormal directions (Gram–Schmidt on smooth patterns).
  Eigen::VectorXd a(length_), b(length_);
  for (int i = 0; i < length_; ++i) {
    a[i] = std::sin(0.031 * i + 0.3);
    b[i] = std::cos(0.017 * i + 1.1);
  }
  a.normalize();
  b -= a.dot(b) * a;
  b.normalize();
  axes_ = {a, b};
  std::mt19937 mode_rng(999);
  std::normal_distribution<double> g(0.0, 0.085 / std::sqrt(3.0));
  modes_.assign(3, std::vector<double>(length_));
  for (auto& m : modes_) {
    for (double& v : m) v = g(mode_rng);
  }
}

std::vector<double> SyntheticMap::Mean(int place) const {
  std::vector<double> m(profile_);
  for (int i = 0; i < length_; ++i) {
    m[i] += embedding_scale_ *
            (positions_[place][0] * axes_[0][i] + positions_[place][1] * axes_[1][i]);
  }
  return m;
}

DetectedPlace SyntheticMap::Frames(int place, int frames, uint32_t seed) const {
  const std::vector<double> mean = Mean(place);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::vector<std::vector<double>> n(frames, std::vector<double>(length_));
  std::vector<double> centre(length_, 0.0);
  for (auto& f : n) {
    double c[3] = {unit(rng), unit(rng), unit(rng)};
    for (int i = 0; i < length_; ++i) {
      f[i] = noise(rng) + c[0] * modes_[0][i] + c[1] * modes_[1][i] + c[2] * modes_[2][i];
      centre[i] += f[i] / frames;
    }
  }
  DetectedPlace d;
  Subplace all;
  for (int k = 0; k < frames; ++k) {
    std::vector<float> x(length_);
    for (int i = 0; i < length_; ++i) x[i] = static_cast<float>(mean[i] + n[k][i] - centre[i]);
    all.members.push_back(k);
    d.frame_ids.push_back(static_cast<uint64_t>(place) * 1000 + k);
    d.descriptors.push_back(std::move(x));
  }
  d.subplaces.push_back(std::move(all));
  return d;
}

absl::StatusOr<SlinkHierarchy> SyntheticMap::Hierarchy() const {
  const int n = size();
  // Candidate edges: every pair in the same or a nearby cell of a grid with
  // about one place per cell, i.e. every pair closer than kReach cells.
  constexpr int kReach = 3;
  const int cells = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(n))));
  const double cell = 2.0 / cells;
  auto cell_of = [&](float v) {
    return std::clamp(static_cast<int>((v + 1.0f) / cell), 0, cells - 1);
  };
  std::vector<std::vector<int>> grid(static_cast<size_t>(cells) * cells);
  for (int i = 0; i < n; ++i) {
    grid[static_cast<size_t>(cell_of(positions_[i][1])) * cells + cell_of(positions_[i][0])]
        .push_back(i);
  }
  struct Edge {
    double w;
    int u, v;
  };
  std::vector<Edge> weighted;
  for (int i = 0; i < n; ++i) {
    const int cx = cell_of(positions_[i][0]), cy = cell_of(positions_[i][1]);
    for (int y = std::max(0, cy - kReach); y <= std::min(cells - 1, cy + kReach); ++y) {
      for (int x = std::max(0, cx - kReach); x <= std::min(cells - 1, cx + kReach); ++x) {
        for (int j : grid[static_cast<size_t>(y) * cells + x]) {
          if (j > i) weighted.push_back({Distance(i, j), i, j});
        }
      }
    }
  }
  // Every pair closer than this is a candidate, so a spanning tree of
  // shorter candidate edges is the exact MST (Kruskal never reaches the rest).
  const double exact_below = embedding_scale_ * kReach * cell;
  std::sort(weighted.begin(), weighted.end(), [](const Edge& x, const Edge& y) {
    return x.w < y.w || (x.w == y.w && (x.u < y.u || (x.u == y.u && x.v < y.v)));
  });
  std::vector<int> parent(n), highest(n);
  std::iota(parent.begin(), parent.end(), 0);
  std::iota(highest.begin(), highest.end(), 0);
  auto find = [&parent](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  std::vector<int> pointer(n);
  std::vector<double> height(n);
  std::iota(pointer.begin(), pointer.end(), 0);
  height.assign(n, std::numeric_limits<double>::infinity());
  int merges = 0;
  double longest = 0.0;
  for (const Edge& e : weighted) {
    const int ru = find(e.u), rv = find(e.v);
    if (ru == rv) continue;
    const int a = std::min(highest[ru], highest[rv]);
    const int b = std::max(highest[ru], highest[rv]);
    pointer[a] = b;
    height[a] = e.w;
    longest = std::max(longest, e.w);
    parent[ru] = rv;
    highest[rv] = b;
    ++merges;
  }
  if (merges != n - 1) return absl::InternalError("candidate graph is not connected");
  if (longest >= exact_below && cells > 2 * kReach + 1) {
    return absl::InternalError("an MST edge is longer than the candidate reach");
  }
  return SlinkHierarchy::FromArrays(std::move(pointer), std::move(height));
}

double SyntheticMap::Distance(int a, int b) const {
  const double dx = positions_[a][0] - positions_[b][0];
  const double dy = positions_[a][1] - positions_[b][1];
  return embedding_scale_ * std::sqrt(dx * dx + dy * dy);
}

absl::StatusOr<PlaceMemory> BuildSyntheticMemory(const SyntheticMap& map,
                                                 const PlaceMemoryOptions& options,
                                                 int frames_per_place) {
  std::vector<DetectedPlace> places;
  places.reserve(map.size());
  for (int i = 0; i < map.size(); ++i) {
    places.push_back(map.Frames(i, frames_per_place, 1000003u * i + 1));
  }
  absl::StatusOr<SlinkHierarchy> hierarchy = map.Hierarchy();
  if (!hierarchy.ok()) return hierarchy.status();
  absl::StatusOr<PlaceMemory> memory = PlaceMemory::Create(options);
  if (!memory.ok()) return memory.status();
  if (absl::Status s = memory->BulkLearn(places, "bench", &*hierarchy); !s.ok()) return s;
  return memory;
}

}  // namespace topos::bench
