// BM_Illumination/<Method>/<W>x<H>: each illumination method on a real
// GardensPoint frame resized to the size (a generated textured frame when the
// data is absent), and BM_JpegDecode/<W>x<H>, decoding the same frame from a
// quality-90 JPEG, as the floor every frame pays anyway.
//
// The target is one core per frame, so each benchmark runs OpenCV with one
// thread (restored afterwards): otherwise cv::boxFilter, cv::cvtColor and
// cv::imdecode may fan out to worker threads whose time the CPU column does
// not show.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "benchmark/benchmark.h"
#include "core/illumination.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace topos {
namespace {

struct FrameSize {
  int width;
  int height;
  const char* source;  // GardensPoint folder whose first frame is used
};

// 640x480 is the target camera; 960x540 and 640x360 are the native day and
// night GardensPoint sizes; 1280x720 (the day frame scaled up) stands for an
// HD camera.
constexpr FrameSize kSizes[] = {{640, 480, "day_right"},
                                {960, 540, "day_right"},
                                {640, 360, "night_right"},
                                {1280, 720, "day_right"}};

struct NamedMethod {
  IlluminationMethod method;
  const char* camel_name;
};

constexpr NamedMethod kMethods[] = {
    {IlluminationMethod::kNone, "None"},
    {IlluminationMethod::kHistogramEqualization, "HistogramEqualization"},
    {IlluminationMethod::kGammaDct, "GammaDct"},
    {IlluminationMethod::kCameraModel, "CameraModel"},
    {IlluminationMethod::kWiener, "Wiener"},
    {IlluminationMethod::kAdaptiveGamma, "AdaptiveGamma"},
};

std::filesystem::path DataDir() {
  if (const char* env = std::getenv("TOPOS_DATA_DIR"); env != nullptr && *env) return env;
  return TOPOS_DATA_DIR;
}

// Shading, stripes and noise, so no method meets a degenerate image.
cv::Mat GeneratedFrame(cv::Size size) {
  cv::Mat frame(size, CV_8UC3);
  cv::RNG rng(7);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      const double shade = 0.5 + 0.5 * std::sin(x * 0.02) * std::cos(y * 0.015);
      const double stripe = ((x / 11 + y / 17) % 2) ? 0.9 : 0.45;
      for (int c = 0; c < 3; ++c) {
        frame.at<cv::Vec3b>(y, x)[c] =
            cv::saturate_cast<uint8_t>(255.0 * shade * stripe * (0.6 + 0.2 * c) + rng.gaussian(8));
      }
    }
  }
  return frame;
}

cv::Mat LoadFrame(const FrameSize& size) {
  const cv::Size target(size.width, size.height);
  const auto path = DataDir() / "GardensPointWalking" / size.source / "Image000.jpg";
  cv::Mat frame = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (frame.empty()) return GeneratedFrame(target);
  if (frame.size() != target) cv::resize(frame, frame, target, 0, 0, cv::INTER_AREA);
  return frame;
}

// Runs OpenCV single-threaded for the lifetime of the object.
class SingleThreadedOpenCv {
 public:
  SingleThreadedOpenCv() : saved_(cv::getNumThreads()) { cv::setNumThreads(1); }
  ~SingleThreadedOpenCv() { cv::setNumThreads(saved_); }
  SingleThreadedOpenCv(const SingleThreadedOpenCv&) = delete;
  SingleThreadedOpenCv& operator=(const SingleThreadedOpenCv&) = delete;

 private:
  int saved_;
};

void BM_Illumination(benchmark::State& state, IlluminationMethod method, cv::Mat frame) {
  SingleThreadedOpenCv one_thread;
  IlluminationOptions options;
  options.method = method;
  for (auto _ : state) {
    auto out = ApplyIllumination(frame, options);
    if (!out.ok()) {
      state.SkipWithError(std::string(out.status().message()).c_str());
      break;
    }
    benchmark::DoNotOptimize(out->data);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["pixels"] = static_cast<double>(frame.total());
}

void BM_JpegDecode(benchmark::State& state, std::vector<uint8_t> jpeg) {
  SingleThreadedOpenCv one_thread;
  for (auto _ : state) {
    cv::Mat decoded = cv::imdecode(jpeg, cv::IMREAD_COLOR);
    if (decoded.empty()) {
      state.SkipWithError("imdecode failed");
      break;
    }
    benchmark::DoNotOptimize(decoded.data);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["jpeg_bytes"] = static_cast<double>(jpeg.size());
}

const bool kRegistered = [] {
  for (const FrameSize& size : kSizes) {
    const cv::Mat frame = LoadFrame(size);
    const std::string dims = std::to_string(size.width) + "x" + std::to_string(size.height);
    for (const NamedMethod& m : kMethods) {
      benchmark::RegisterBenchmark(
          ("BM_Illumination/" + std::string(m.camel_name) + "/" + dims).c_str(), BM_Illumination,
          m.method, frame)
          ->Unit(benchmark::kMicrosecond);
    }
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", frame, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90});
    benchmark::RegisterBenchmark(("BM_JpegDecode/" + dims).c_str(), BM_JpegDecode, jpeg)
        ->Unit(benchmark::kMicrosecond);
  }
  return true;
}();

}  // namespace
}  // namespace topos
