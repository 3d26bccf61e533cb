// The cost of kBestPlace's band rule (core/place_memory.h): Recognize with
// the map defaults' memory options, the rule off (band = 0) and on
// (band = 1, τ_band 0.5, margin 0.25, half the frames: docs/evaluation/
// band-rule.md), on a route of N learned places of 15 frames (the view-change
// detector's median) of the map defaults' 756-value place view, learned in
// order so consecutive places are linked. Queries are 15 noisy frames of a
// learned place (ρ ≈ 0.77 with their counterparts, like a night revisit) and
// τ_r is raised above every score, so rules 1-2 always decline and the band
// rule runs on every query: its worst case per place, not the typical one.
// Counter: recognised_fraction.
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "benchmark/benchmark.h"
#include "core/detected_place.h"
#include "core/pipeline_options.h"
#include "core/place_memory.h"

namespace topos {
namespace {

constexpr int kFrames = 15;

std::vector<float> RandomView(std::mt19937* rng, int dim) {
  std::uniform_real_distribution<float> u(1.0f, 2.0f);
  std::vector<float> v(dim);
  for (float& x : v) x = u(*rng);
  return v;
}

DetectedPlace Place(const std::vector<std::vector<float>>& frames, uint64_t first_id) {
  DetectedPlace d;
  Subplace s;
  const size_t dim = frames.front().size();
  d.mean.assign(dim, 0.0f);
  for (size_t f = 0; f < frames.size(); ++f) {
    d.frame_ids.push_back(first_id + f);
    d.descriptors.push_back(frames[f]);
    s.members.push_back(static_cast<int>(f));
    for (size_t i = 0; i < dim; ++i) d.mean[i] += frames[f][i] / static_cast<float>(frames.size());
  }
  s.mean = d.mean;
  d.subplaces.push_back(s);
  return d;
}

struct Route {
  std::unique_ptr<PlaceMemory> memory;
  std::vector<DetectedPlace> queries;
};

Route& GetRoute(int places, bool band) {
  static std::map<std::pair<int, bool>, Route> routes;
  Route& r = routes[{places, band}];
  if (r.memory) return r;
  PlaceMemoryOptions o = DefaultPipelineOptions().memory;
  o.recognition_threshold = 100.0;  // rules 1-2 always decline
  if (band) {
    o.band_threshold = 0.5;
    o.band_margin = 0.25;
    o.band_fraction = 0.5;
  }
  r.memory = std::make_unique<PlaceMemory>(*PlaceMemory::Create(o));
  std::mt19937 rng(7);
  std::vector<std::vector<std::vector<float>>> learned;
  uint64_t previous = 0;
  for (int p = 0; p < places; ++p) {
    std::vector<std::vector<float>> frames;
    for (int f = 0; f < kFrames; ++f) frames.push_back(RandomView(&rng, o.descriptor_length));
    absl::StatusOr<Decision> d =
        r.memory->Learn(Place(frames, 1000u * p), "learner", {.previous_place_id = previous});
    previous = d.ok() ? d->place_id : 0;
    learned.push_back(std::move(frames));
  }
  for (int q = 0; q < 32; ++q) {
    const std::vector<std::vector<float>>& target = learned[(q * 7919) % places];
    std::vector<std::vector<float>> frames;
    for (const std::vector<float>& x : target) {
      const std::vector<float> noise = RandomView(&rng, o.descriptor_length);
      std::vector<float> y(x.size());
      for (size_t i = 0; i < x.size(); ++i) y[i] = 0.55f * x[i] + 0.45f * noise[i];
      frames.push_back(std::move(y));
    }
    r.queries.push_back(Place(frames, 1u << 30));
  }
  return r;
}

void BM_BandRule(benchmark::State& state) {
  Route& r = GetRoute(static_cast<int>(state.range(0)), state.range(1) != 0);
  size_t next = 0;
  int recognised = 0, total = 0;
  for (auto _ : state) {
    absl::StatusOr<Recognition> rec = r.memory->Recognize(r.queries[next++ % r.queries.size()]);
    if (!rec.ok()) {
      state.SkipWithError(std::string(rec.status().message()).c_str());
      return;
    }
    recognised += rec->recognized ? 1 : 0;
    ++total;
    benchmark::DoNotOptimize(rec);
  }
  state.counters["recognised_fraction"] = total > 0 ? static_cast<double>(recognised) / total : 0.0;
}

BENCHMARK(BM_BandRule)
    ->Args({64, 0})
    ->Args({64, 1})
    ->Args({1000, 0})
    ->Args({1000, 1})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace topos
