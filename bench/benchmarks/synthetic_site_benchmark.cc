// Rendering speed of the synthetic site (bench/lib/synthetic_site.h): one
// frame per iteration, cycling along the route.
#include <string>

#include "absl/strings/str_cat.h"
#include "bench/lib/synthetic_site.h"
#include "benchmark/benchmark.h"

namespace topos::bench {
namespace {

void RenderFrames(benchmark::State& state, LightingCondition condition, int width, int height) {
  SiteOptions options;
  options.condition = condition;
  options.width = width;
  options.height = height;
  options.frames = 200;
  auto site = SyntheticSite::Create(options);
  if (!site.ok()) {
    state.SkipWithError(std::string(site.status().message()).c_str());
    return;
  }
  int index = 0;
  for (auto _ : state) {
    auto frame = site->Render(index);
    benchmark::DoNotOptimize(frame);
    index = (index + 1) % site->frame_count();
  }
  state.SetItemsProcessed(state.iterations());
}

void RegisterAll() {
  for (LightingCondition c :
       {LightingCondition::kCloudy, LightingCondition::kSunny, LightingCondition::kNight}) {
    for (auto [w, h] : {std::pair{160, 120}, std::pair{640, 480}}) {
      benchmark::RegisterBenchmark(
          absl::StrCat("BM_SyntheticSite/Render/", std::string(LightingConditionName(c)), "/", w,
                       "x", h)
              .c_str(),
          [c, w = w, h = h](benchmark::State& state) { RenderFrames(state, c, w, h); })
          ->Unit(benchmark::kMillisecond);
    }
  }
}

const bool kRegistered = (RegisterAll(), true);

}  // namespace
}  // namespace topos::bench
