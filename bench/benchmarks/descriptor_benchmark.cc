// Bubble descriptor benchmarks.
//
//   BM_Descriptor/<W>x<H>            steps 3-4 only (from an illuminated image)
//   BM_Pipeline/<Method>/<W>x<H>     BubbleDescriptor::Compute, illumination included
//   BM_FilterBankFilter2D/640x480    the naive path's five full-frame cv::filter2D
//                                    calls, for the ratio against BM_Descriptor
//   BM_GradientBlock/<W>x<H>         the gradient block alone (core/gradient_block.h),
//                                    from an illuminated image
//   BM_MapDefaults/<W>x<H>           Compute with the map defaults
//                                    (core/pipeline_options.h): gamma DCT, bubbles and
//                                    gradient block
//
// Frames are GardensPoint day frames resized to the benchmark size when the
// data is present, a deterministic synthetic card otherwise (the label says
// which).
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "benchmark/benchmark.h"
#include "core/bubble_descriptor.h"
#include "core/filter_bank.h"
#include "core/gradient_block.h"
#include "core/illumination.h"
#include "core/pipeline_options.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace topos {
namespace {

// The speed target is per core: keep OpenCV's own thread pool out of the
// measurement. (Restoring the old setting after each run would rebuild the
// pool inside the timed region of the next benchmark, so it stays at 1 for
// the rest of the process.)
void UseOneOpenCvThread() {
  if (cv::getNumThreads() != 1) cv::setNumThreads(1);
}

struct BenchFrame {
  cv::Mat image;
  std::string source;
};

BenchFrame LoadFrame(int width, int height) {
  const std::filesystem::path path =
      std::filesystem::path(TOPOS_DATA_DIR) / "GardensPointWalking" / "day_right" / "Image050.jpg";
  cv::Mat image;
  if (std::filesystem::exists(path)) image = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (!image.empty()) {
    cv::resize(image, image, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    return {image, "gardens_point"};
  }
  image.create(height, width, CV_8UC3);
  cv::RNG rng(1);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(image, image, cv::Size(9, 9), 3);
  return {image, "synthetic"};
}

std::unique_ptr<BubbleDescriptor> MakeDescriptor(IlluminationMethod method) {
  BubbleDescriptorOptions options;
  options.illumination.method = method;
  auto descriptor = BubbleDescriptor::Create(options);
  return descriptor.ok() ? *std::move(descriptor) : nullptr;
}

void BM_Descriptor(benchmark::State& state, int width, int height) {
  UseOneOpenCvThread();
  const auto descriptor = MakeDescriptor(IlluminationMethod::kNone);
  const BenchFrame frame = LoadFrame(width, height);
  // The descriptor runs on the working-size frame (960x540 becomes 640x360).
  const cv::Mat working = *descriptor->ToWorkingSize(frame.image);
  cv::Mat illuminated;
  working.convertTo(illuminated, CV_32FC3, 1.0 / 255.0);
  FrameFeatures features;
  for (auto _ : state) {
    if (!descriptor->ComputeFromIlluminated(illuminated, working, &features).ok()) {
      state.SkipWithError("ComputeFromIlluminated failed");
      break;
    }
    benchmark::DoNotOptimize(features.descriptor.data());
  }
  state.SetLabel(frame.source);
}

void BM_Pipeline(benchmark::State& state, IlluminationMethod method, int width, int height) {
  UseOneOpenCvThread();
  const auto descriptor = MakeDescriptor(method);
  const BenchFrame frame = LoadFrame(width, height);
  FrameFeatures features;
  for (auto _ : state) {
    if (!descriptor->Compute(frame.image, &features).ok()) {
      state.SkipWithError("Compute failed");
      break;
    }
    benchmark::DoNotOptimize(features.descriptor.data());
  }
  state.SetLabel(frame.source);
}

void BM_GradientBlock(benchmark::State& state, int width, int height) {
  UseOneOpenCvThread();
  const BenchFrame frame = LoadFrame(width, height);
  cv::Mat illuminated;
  frame.image.convertTo(illuminated, CV_32FC3, 1.0 / 255.0);
  const GradientBlock block;
  std::vector<float> values(GradientBlock::kLength);
  for (auto _ : state) {
    if (!block.Compute(illuminated, values).ok()) {
      state.SkipWithError("GradientBlock::Compute failed");
      break;
    }
    benchmark::DoNotOptimize(values.data());
  }
  state.SetLabel(frame.source);
}

void BM_MapDefaults(benchmark::State& state, int width, int height) {
  UseOneOpenCvThread();
  auto descriptor = BubbleDescriptor::Create(DefaultPipelineOptions().descriptor);
  if (!descriptor.ok()) {
    state.SkipWithError("BubbleDescriptor::Create failed");
    return;
  }
  const BenchFrame frame = LoadFrame(width, height);
  FrameFeatures features;
  for (auto _ : state) {
    if (!(*descriptor)->Compute(frame.image, &features).ok()) {
      state.SkipWithError("Compute failed");
      break;
    }
    benchmark::DoNotOptimize(features.descriptor.data());
  }
  state.SetLabel(frame.source);
}

void BM_FilterBankFilter2D(benchmark::State& state, int width, int height) {
  UseOneOpenCvThread();
  const BenchFrame frame = LoadFrame(width, height);
  cv::Mat grey;
  cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(grey, CV_32F, 1.0 / 255.0);
  const absl::StatusOr<FilterBank> bank = FilterBank::Create();
  std::vector<cv::Mat> kernels;
  for (const SpatialFilter& filter : bank->filters()) {
    cv::Mat kernel;
    filter.kernel.convertTo(kernel, CV_32F);
    kernels.push_back(kernel);
  }
  cv::Mat response;
  for (auto _ : state) {
    for (const cv::Mat& kernel : kernels) {
      cv::filter2D(grey, response, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_REFLECT_101);
      benchmark::DoNotOptimize(response.data);
    }
  }
  state.SetLabel(frame.source);
}

// Names as in the benchmark naming convention (BM_Pipeline/AdaptiveGamma/...).
const char* CamelName(IlluminationMethod method) {
  switch (method) {
    case IlluminationMethod::kNone:
      return "None";
    case IlluminationMethod::kHistogramEqualization:
      return "HistogramEqualization";
    case IlluminationMethod::kGammaDct:
      return "GammaDct";
    case IlluminationMethod::kCameraModel:
      return "CameraModel";
    case IlluminationMethod::kWiener:
      return "Wiener";
    case IlluminationMethod::kAdaptiveGamma:
      return "AdaptiveGamma";
  }
  return "Unknown";
}

struct Size {
  int width, height;
};
constexpr Size kSizes[] = {{640, 480}, {960, 540}, {640, 360}, {1280, 720}};

int RegisterAll() {
  for (const Size& size : kSizes) {
    const std::string suffix = std::to_string(size.width) + "x" + std::to_string(size.height);
    benchmark::RegisterBenchmark(("BM_Descriptor/" + suffix).c_str(), BM_Descriptor, size.width,
                                 size.height)
        ->Unit(benchmark::kMillisecond);
  }
  for (IlluminationMethod method :
       {IlluminationMethod::kNone, IlluminationMethod::kHistogramEqualization,
        IlluminationMethod::kGammaDct, IlluminationMethod::kCameraModel,
        IlluminationMethod::kWiener, IlluminationMethod::kAdaptiveGamma}) {
    for (const Size& size : kSizes) {
      const std::string name = "BM_Pipeline/" + std::string(CamelName(method)) + "/" +
                               std::to_string(size.width) + "x" + std::to_string(size.height);
      benchmark::RegisterBenchmark(name.c_str(), BM_Pipeline, method, size.width, size.height)
          ->Unit(benchmark::kMillisecond);
    }
  }
  benchmark::RegisterBenchmark("BM_FilterBankFilter2D/640x480", BM_FilterBankFilter2D, 640, 480)
      ->Unit(benchmark::kMillisecond);
  for (const Size& size : kSizes) {
    const std::string suffix = std::to_string(size.width) + "x" + std::to_string(size.height);
    benchmark::RegisterBenchmark(("BM_GradientBlock/" + suffix).c_str(), BM_GradientBlock,
                                 size.width, size.height)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_MapDefaults/" + suffix).c_str(), BM_MapDefaults, size.width,
                                 size.height)
        ->Unit(benchmark::kMillisecond);
  }
  return 0;
}

[[maybe_unused]] const int registered = RegisterAll();

}  // namespace
}  // namespace topos
