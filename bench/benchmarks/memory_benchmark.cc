// Place memory latency and size at 10 .. 100000 learned places.
//
// The fixture is the synthetic fleet map of bench/lib/synthetic_map.h (N
// places of 4 frames, the exact single-linkage hierarchy handed to
// PlaceMemory::BulkLearn), built once per process and size. Queries are 8
// fresh frames of a learned place.
//
// The second argument is the descriptor length: 600 (the bubbles; default
// PlaceMemoryOptions, the thesis's τ_r 1.8 walk) or 756 (the map defaults'
// place view, the gradient block, with DefaultPipelineOptions().memory: the
// best-place rule, one column of sideways shift, SVM γ 0.1).
//
// Each benchmark iteration runs a batch of operations (50 recognitions or 20
// learns), each timed here, so the percentiles have samples even when a
// 100000-place iteration takes most of --benchmark_min_time.
// Counters: p50_ms / p99_ms / max_ms over those per-operation wall timings
// and cpu_p50_ms / cpu_p99_ms / cpu_max_ms over their thread CPU times;
// descriptor_length;
// for BM_Learn
// also changed_nodes (tree nodes whose SLINK entry changed, i.e. the new
// leaf's ancestors, refreshed per learn), exact_distances (anchor distances
// SLINK needed exactly, per learn; the rest were lower bounds) and trainings
// (SVMs trained per learn);
// bytes_per_place = PlaceMemory::MemoryBytes() / N, build_s = fixture build
// time. BM_Learn learns into a copy of the fixture (the shared 100000
// fixtures themselves at N = 100000, growing them by at most 0.05%).
// BM_Learn's third argument is PlaceMemoryOptions::node_retrain_budget (-1:
// unlimited, every changed node retrains in its learn; core/place_memory.h,
// bounded retraining), set on the shared fixture for the run; counters
// pending_end (retrains still pending after the run, then done untimed so
// the next run starts from the same memory) and max_trainings (the most
// SVMs one learn trained).
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <ctime>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "bench/lib/synthetic_map.h"
#include "benchmark/benchmark.h"
#include "core/detected_place.h"
#include "core/frame_features.h"
#include "core/place_memory.h"
#include "core/pipeline_options.h"

namespace topos {
namespace {

constexpr int kFramesPerPlace = 4;
constexpr int kQueryFrames = 8;
constexpr int kRecognizeBatch = 50;
constexpr int kLearnBatch = 20;

using bench::SyntheticMap;

// The memory options of a descriptor length (see the file comment).
PlaceMemoryOptions OptionsFor(int length) {
  if (length == kGradientBlockLength) return DefaultPipelineOptions().memory;
  PlaceMemoryOptions options;
  options.descriptor_length = length;
  return options;
}

struct Fixture {
  std::unique_ptr<SyntheticMap> map;
  std::unique_ptr<PlaceMemory> memory;
  double build_seconds = 0.0;
  std::string error;
};

Fixture& GetFixture(int n, int length) {
  static std::map<std::pair<int, int>, Fixture> fixtures;
  Fixture& f = fixtures[{n, length}];
  if (f.memory != nullptr || !f.error.empty()) return f;
  const auto start = std::chrono::steady_clock::now();
  f.map = std::make_unique<SyntheticMap>(n, length);
  absl::StatusOr<PlaceMemory> memory =
      bench::BuildSyntheticMemory(*f.map, OptionsFor(length), kFramesPerPlace);
  if (!memory.ok()) {
    f.error = std::string(memory.status().message());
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

// p50/p99/max of per-operation wall times (p50_ms, p99_ms, max_ms) and of their CPU
// times (cpu_p50_ms, cpu_p99_ms, cpu_max_ms: what one core spends, robust to a loaded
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
  state.counters["max_ms"] = ms.back();
  state.counters["cpu_max_ms"] = cpu.back();
}

void BM_Recognize(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const int length = static_cast<int>(state.range(1));
  Fixture& f = GetFixture(n, length);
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
  state.counters["descriptor_length"] = length;
  state.counters["bytes_per_place"] = static_cast<double>(f.memory->MemoryBytes()) / n;
  state.counters["build_s"] = f.build_seconds;
}

void BM_Learn(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const int length = static_cast<int>(state.range(1));
  Fixture& f = GetFixture(n, length);
  if (!f.error.empty()) {
    state.SkipWithError(f.error.c_str());
    return;
  }
  std::unique_ptr<PlaceMemory> copy;
  if (n < 100000) copy = std::make_unique<PlaceMemory>(*f.memory);
  PlaceMemory& memory = copy != nullptr ? *copy : *f.memory;
  const int budget = static_cast<int>(state.range(2));
  if (absl::Status s = memory.SetNodeRetrainBudget(budget); !s.ok()) {
    state.SkipWithError(std::string(s.message()).c_str());
    return;
  }
  // New places at fresh positions of a second map of the same area.
  SyntheticMap fresh(64, length);
  std::vector<double> ms, cpu;
  int next = 0;
  int64_t path_nodes = 0;
  int64_t exact_distances = 0;
  const int64_t trainings_before = memory.training_count();
  int64_t max_trainings = 0;
  for (auto _ : state) {
    for (int op = 0; op < kLearnBatch; ++op) {
      state.PauseTiming();
      const DetectedPlace place = fresh.Frames(next % 64, kFramesPerPlace, 31 + next);
      ++next;
      state.ResumeTiming();
      const int64_t trained = memory.training_count();
      const OperationTimer timer;
      absl::StatusOr<Decision> d = memory.Learn(place, "bench");
      cpu.push_back(timer.CpuMs());
      ms.push_back(timer.WallMs());
      max_trainings = std::max(max_trainings, memory.training_count() - trained);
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
  state.counters["max_trainings"] = static_cast<double>(max_trainings);
  state.counters["pending_end"] = memory.pending_retrains();
  ReportPercentiles(state, std::move(ms), std::move(cpu));
  state.counters["descriptor_length"] = length;
  state.counters["bytes_per_place"] = static_cast<double>(memory.MemoryBytes()) / memory.size();
  // After the timed loop: not counted.
  memory.RetrainPending(-1);
  (void)memory.SetNodeRetrainBudget(-1);
}

void Sizes(benchmark::internal::Benchmark* b) {
  for (int n : {10, 100, 1000, 10000, 100000}) b->Args({n, kBubbleDescriptorLength});
  for (int n : {1000, 10000, 100000}) b->Args({n, kGradientBlockLength});
  b->Unit(benchmark::kMillisecond);
}

// BM_Learn: unlimited retraining at every size, and the budgets of
// BENCHMARKS.md ("Bounded retraining") at 10^5 places.
void LearnSizes(benchmark::internal::Benchmark* b) {
  for (int n : {10, 100, 1000, 10000, 100000}) b->Args({n, kBubbleDescriptorLength, -1});
  for (int n : {1000, 10000, 100000}) b->Args({n, kGradientBlockLength, -1});
  for (int budget : {16, 24, 32}) b->Args({100000, kGradientBlockLength, budget});
  b->Unit(benchmark::kMillisecond);
}

BENCHMARK(BM_Recognize)->Apply(Sizes);
BENCHMARK(BM_Learn)->Apply(LearnSizes);

}  // namespace
}  // namespace topos
