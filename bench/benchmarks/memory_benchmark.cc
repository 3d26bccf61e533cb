// Place memory latency and size at 10 .. 100000 learned places.
//
// Synthetic fleet map: N places spread uniformly over a 2-D area (z in
// [-1, 1]²). A place's mean descriptor is a common positive log-like profile
// (10 + 3 sin(0.05 i)) plus an isometric linear embedding of its position
// (two orthonormal 600-d directions, scaled so each coordinate moves by at
// most about ±3); its 4 frames vary around that mean along 3 fixed
// directions (sd 0.085 per value in total, like viewpoint changes) plus
// isotropic noise (sd 0.01), re-centred so the frames' mean is the place mean. Queries are 8 fresh
// frames of a learned place.
//
// Because the embedding is isometric, the Euclidean distances between place
// means equal (up to float rounding) the 2-D distances between positions, so
// the fixture gets the exact single-linkage hierarchy from Kruskal's MST over
// the 2-D neighbour pairs (a grid of about one place per cell, pairs within 3
// cells; the build checks that every MST edge is shorter than that reach, which
// makes the MST exact), in O(N log N) instead of SLINK's O(N² d), and hands it
// to PlaceMemory::BulkLearn. Each fixture is built once per process and reused.
//
// Each benchmark iteration runs a batch of operations (50 recognitions or 20
// learns), each timed here, so the percentiles have samples even when a
// 100000-place iteration takes most of --benchmark_min_time.
// Counters: p50_ms / p99_ms over those per-operation wall timings and
// cpu_p50_ms / cpu_p99_ms over their thread CPU times; for BM_Learn
// also changed_nodes (tree nodes whose SLINK entry changed, i.e. the new
// leaf's ancestors, refreshed per learn), exact_distances (anchor distances
// SLINK needed exactly, per learn; the rest were lower bounds) and trainings
// (SVMs trained per learn);
// bytes_per_place = PlaceMemory::MemoryBytes() / N, build_s = fixture build
// time. BM_Learn learns into a copy of the fixture (the shared 100000 fixture
// itself at N = 100000, growing it by at most 0.05%).
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <ctime>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "benchmark/benchmark.h"
#include "core/detected_place.h"
#include "core/place_memory.h"
#include "core/slink.h"

namespace topos {
namespace {

constexpr int kDim = kBubbleDescriptorLength;
constexpr int kFramesPerPlace = 4;
constexpr int kQueryFrames = 8;
constexpr int kRecognizeBatch = 50;
constexpr int kLearnBatch = 20;
constexpr double kEmbeddingScale = 52.0;  // ≈ 3 · sqrt(300): ±3 per value at |z| = 1

class SyntheticMap {
 public:
  explicit SyntheticMap(int count) : positions_(count) {
    std::mt19937 rng(12345);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (auto& p : positions_) p = {u(rng), u(rng)};
    profile_.resize(kDim);
    for (int i = 0; i < kDim; ++i) profile_[i] = 10.0 + 3.0 * std::sin(0.05 * i);
    // Two orthonormal directions (Gram–Schmidt on smooth patterns).
    Eigen::VectorXd a(kDim), b(kDim);
    for (int i = 0; i < kDim; ++i) {
      a[i] = std::sin(0.031 * i + 0.3);
      b[i] = std::cos(0.017 * i + 1.1);
    }
    a.normalize();
    b -= a.dot(b) * a;
    b.normalize();
    axes_ = {a, b};
    std::mt19937 mode_rng(999);
    std::normal_distribution<double> g(0.0, 0.085 / std::sqrt(3.0));
    modes_.assign(3, std::vector<double>(kDim));
    for (auto& m : modes_) {
      for (double& v : m) v = g(mode_rng);
    }
  }

  int size() const { return static_cast<int>(positions_.size()); }

  std::vector<double> Mean(int place) const {
    std::vector<double> m(profile_);
    for (int i = 0; i < kDim; ++i) {
      m[i] += kEmbeddingScale *
              (positions_[place][0] * axes_[0][i] + positions_[place][1] * axes_[1][i]);
    }
    return m;
  }

  DetectedPlace Frames(int place, int frames, uint32_t seed) const {
    const std::vector<double> mean = Mean(place);
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 0.01);
    std::normal_distribution<double> unit(0.0, 1.0);
    std::vector<std::vector<double>> n(frames, std::vector<double>(kDim));
    std::vector<double> centre(kDim, 0.0);
    for (auto& f : n) {
      double c[3] = {unit(rng), unit(rng), unit(rng)};
      for (int i = 0; i < kDim; ++i) {
        f[i] = noise(rng) + c[0] * modes_[0][i] + c[1] * modes_[1][i] + c[2] * modes_[2][i];
        centre[i] += f[i] / frames;
      }
    }
    DetectedPlace d;
    Subplace all;
    for (int k = 0; k < frames; ++k) {
      std::vector<float> x(kDim);
      for (int i = 0; i < kDim; ++i) x[i] = static_cast<float>(mean[i] + n[k][i] - centre[i]);
      all.members.push_back(k);
      d.frame_ids.push_back(static_cast<uint64_t>(place) * 1000 + k);
      d.descriptors.push_back(std::move(x));
    }
    d.subplaces.push_back(std::move(all));
    return d;
  }

  // The exact single-linkage hierarchy of the place means, in place order:
  // Delaunay edges -> Kruskal MST -> pointer representation (a merge of
  // clusters with highest leaves a < b sets π(a) = b, λ(a) = height).
  absl::StatusOr<SlinkHierarchy> Hierarchy() const {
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
    const double exact_below = kEmbeddingScale * kReach * cell;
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

 private:
  double Distance(int a, int b) const {
    const double dx = positions_[a][0] - positions_[b][0];
    const double dy = positions_[a][1] - positions_[b][1];
    return kEmbeddingScale * std::sqrt(dx * dx + dy * dy);
  }

  std::vector<std::array<float, 2>> positions_;
  std::vector<double> profile_;
  std::array<Eigen::VectorXd, 2> axes_;
  std::vector<std::vector<double>> modes_;
};

struct Fixture {
  std::unique_ptr<SyntheticMap> map;
  std::unique_ptr<PlaceMemory> memory;
  double build_seconds = 0.0;
  std::string error;
};

Fixture& GetFixture(int n) {
  static std::map<int, Fixture> fixtures;
  Fixture& f = fixtures[n];
  if (f.memory != nullptr || !f.error.empty()) return f;
  const auto start = std::chrono::steady_clock::now();
  f.map = std::make_unique<SyntheticMap>(n);
  std::vector<DetectedPlace> places;
  places.reserve(n);
  for (int i = 0; i < n; ++i) places.push_back(f.map->Frames(i, kFramesPerPlace, 1000003u * i + 1));
  absl::StatusOr<SlinkHierarchy> hierarchy = f.map->Hierarchy();
  absl::StatusOr<PlaceMemory> memory = PlaceMemory::Create({});
  if (!hierarchy.ok() || !memory.ok()) {
    f.error =
        std::string(hierarchy.ok() ? memory.status().message() : hierarchy.status().message());
    return f;
  }
  if (absl::Status s = memory->BulkLearn(places, "bench", &*hierarchy); !s.ok()) {
    f.error = std::string(s.message());
    return f;
  }
  f.memory = std::make_unique<PlaceMemory>(*std::move(memory));
  f.build_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return f;
}

// Wall and this thread's CPU time of one operation, in milliseconds.
class OperationTimer {
 public:
  OperationTimer() : wall_(std::chrono::steady_clock::now()), cpu_(ThreadCpuSeconds()) {}
  double WallMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall_)
        .count();
  }
  double CpuMs() const { return 1e3 * (ThreadCpuSeconds() - cpu_); }

 private:
  static double ThreadCpuSeconds() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  }
  std::chrono::steady_clock::time_point wall_;
  double cpu_;
};

// p50/p99 of per-operation wall times (p50_ms, p99_ms) and of their CPU
// times (cpu_p50_ms, cpu_p99_ms: what one core spends, robust to a loaded
// host where wall time includes waiting for a core).
void ReportPercentiles(benchmark::State& state, std::vector<double> ms, std::vector<double> cpu) {
  auto at = [](std::vector<double>& v, double q) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
  };
  state.counters["p50_ms"] = at(ms, 0.50);
  state.counters["p99_ms"] = at(ms, 0.99);
  state.counters["cpu_p50_ms"] = at(cpu, 0.50);
  state.counters["cpu_p99_ms"] = at(cpu, 0.99);
}

void BM_Recognize(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  Fixture& f = GetFixture(n);
  if (!f.error.empty()) {
    state.SkipWithError(f.error.c_str());
    return;
  }
  std::vector<DetectedPlace> queries;
  for (int q = 0; q < 64; ++q)
    queries.push_back(f.map->Frames((q * 7919) % n, kQueryFrames, 777 + q));
  std::vector<double> ms, cpu;
  int recognised = 0;
  size_t next = 0;
  for (auto _ : state) {
    for (int op = 0; op < kRecognizeBatch; ++op) {
      const OperationTimer timer;
      absl::StatusOr<Recognition> r = f.memory->Recognize(queries[next++ % queries.size()]);
      cpu.push_back(timer.CpuMs());
      ms.push_back(timer.WallMs());
      if (!r.ok()) {
        state.SkipWithError(std::string(r.status().message()).c_str());
        return;
      }
      recognised += r->recognized ? 1 : 0;
      benchmark::DoNotOptimize(r);
    }
  }
  state.SetItemsProcessed(static_cast<int64_t>(ms.size()));
  state.counters["recognised_fraction"] =
      static_cast<double>(recognised) / static_cast<double>(ms.size());
  ReportPercentiles(state, std::move(ms), std::move(cpu));
  state.counters["bytes_per_place"] = static_cast<double>(f.memory->MemoryBytes()) / n;
  state.counters["build_s"] = f.build_seconds;
}

void BM_Learn(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  Fixture& f = GetFixture(n);
  if (!f.error.empty()) {
    state.SkipWithError(f.error.c_str());
    return;
  }
  std::unique_ptr<PlaceMemory> copy;
  if (n < 100000) copy = std::make_unique<PlaceMemory>(*f.memory);
  PlaceMemory& memory = copy != nullptr ? *copy : *f.memory;
  // New places at fresh positions of a second map of the same area.
  SyntheticMap fresh(64);
  std::vector<double> ms, cpu;
  int next = 0;
  int64_t path_nodes = 0;
  int64_t exact_distances = 0;
  const int64_t trainings_before = memory.training_count();
  for (auto _ : state) {
    for (int op = 0; op < kLearnBatch; ++op) {
      state.PauseTiming();
      const DetectedPlace place = fresh.Frames(next % 64, kFramesPerPlace, 31 + next);
      ++next;
      state.ResumeTiming();
      const OperationTimer timer;
      absl::StatusOr<Decision> d = memory.Learn(place, "bench");
      cpu.push_back(timer.CpuMs());
      ms.push_back(timer.WallMs());
      if (!d.ok()) {
        state.SkipWithError(std::string(d.status().message()).c_str());
        return;
      }
      path_nodes += static_cast<int64_t>(d->changed_nodes.size());
      exact_distances += memory.tree().last_exact_distances();
      benchmark::DoNotOptimize(d);
    }
  }
  state.SetItemsProcessed(static_cast<int64_t>(ms.size()));
  const double learns = static_cast<double>(ms.size());
  state.counters["changed_nodes"] = static_cast<double>(path_nodes) / learns;
  state.counters["exact_distances"] = static_cast<double>(exact_distances) / learns;
  state.counters["trainings"] =
      static_cast<double>(memory.training_count() - trainings_before) / learns;
  ReportPercentiles(state, std::move(ms), std::move(cpu));
  state.counters["bytes_per_place"] = static_cast<double>(memory.MemoryBytes()) / memory.size();
}

BENCHMARK(BM_Recognize)
    ->Arg(10)
    ->Arg(100)
    ->Arg(1000)
    ->Arg(10000)
    ->Arg(100000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Learn)->Arg(10)->Arg(100)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(
    benchmark::kMillisecond);

}  // namespace
}  // namespace topos
