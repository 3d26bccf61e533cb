// Place detection costs: one Push into a place of a given size (χ², the
// incremental SLINK insertion of the frame into the place's subplace
// hierarchy), and closing a place (the subplace cut and means).
#include <random>
#include <vector>

#include "benchmark/benchmark.h"
#include "core/frame_features.h"
#include "core/place_detector.h"
#include "core/slink.h"
#include "core/subplaces.h"

namespace topos {
namespace {

// Frames of `clusters` scenes (random bases in [1, 3]) with 0.5% noise, as
// in the detector tests: coherent within a scene.
std::vector<FrameFeatures> SceneFrames(int count, int clusters, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> value(1.0f, 3.0f);
  std::normal_distribution<float> noise(0.0f, 0.005f);
  std::vector<std::vector<float>> bases(clusters, std::vector<float>(kBubbleDescriptorLength));
  for (auto& base : bases) {
    for (float& v : base) v = value(rng);
  }
  std::vector<FrameFeatures> frames(count);
  for (int i = 0; i < count; ++i) {
    frames[i].descriptor = bases[i % clusters];
    for (float& v : frames[i].descriptor) v *= 1.0f + noise(rng);
    frames[i].value_mean = 0.5f;
    frames[i].value_variance = 0.05f;
  }
  return frames;
}

void BM_DetectorPush(benchmark::State& state) {
  const int place_size = static_cast<int>(state.range(0));
  std::vector<FrameFeatures> frames = SceneFrames(place_size + 1, 1, 1);
  PlaceDetector filled = *PlaceDetector::Create(PlaceDetectorOptions{});
  for (int i = 0; i < place_size; ++i) {
    if (!filled.Push(i, frames[i]).ok()) state.SkipWithError("push failed");
  }
  for (auto _ : state) {
    state.PauseTiming();
    PlaceDetector detector = filled;  // keep the place at `place_size` frames
    state.ResumeTiming();
    absl::StatusOr<FrameResult> r = detector.Push(place_size, frames[place_size]);
    benchmark::DoNotOptimize(r);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_DetectorPush)->Arg(15)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

void BM_Subplaces(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::vector<FrameFeatures> frames = SceneFrames(n, 3, 2);
  std::vector<std::vector<float>> descriptors;
  SlinkHierarchy hierarchy;
  for (const FrameFeatures& f : frames) {
    InsertDescriptor(descriptors, f.descriptor, &hierarchy);
    descriptors.push_back(f.descriptor);
  }
  for (auto _ : state) {
    absl::StatusOr<std::vector<Subplace>> subplaces = ComputeSubplaces(hierarchy, descriptors);
    benchmark::DoNotOptimize(subplaces);
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Subplaces)->Arg(15)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace topos
