// Server benchmarks: image header checks and decoding, synced RocksDB
// batches, and whole Navigate streams over loopback gRPC.
#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "bench/lib/load_generator.h"
#include "bench/lib/synthetic_descriptors.h"
#include "benchmark/benchmark.h"
#include "core/area_resize.h"
#include "core/frame_features.h"
#include "core/place_thumbnail.h"
#include "core/working_size.h"
#include "grpcpp/grpcpp.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "server/image_decoder.h"
#include "server/topos_server.h"
#include "storage/map_store.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos {
namespace {

std::filesystem::path FreshDir(const std::string& name) {
  std::filesystem::path dir = std::filesystem::temp_directory_path() /
                              ("topos-bench-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  return dir;
}

std::string NoiseJpeg(int width, int height) {
  cv::Mat image(height, width, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  std::vector<uchar> bytes;
  cv::imencode(".jpg", image, bytes);
  return std::string(bytes.begin(), bytes.end());
}

void BM_ParseImageHeader(benchmark::State& state) {
  const std::string jpeg = NoiseJpeg(960, 540);
  for (auto _ : state) {
    auto header = server::ParseImageHeader(jpeg, "data");
    benchmark::DoNotOptimize(header);
  }
}
BENCHMARK(BM_ParseImageHeader)->Name("BM_ParseImageHeader/960x540");

void BM_DecodeJpeg(benchmark::State& state) {
  topos::v1::EncodedImage image;
  image.set_data(NoiseJpeg(960, 540));
  image.set_width(960);
  image.set_height(540);
  server::ImageDecoder decoder(16 << 20);
  for (auto _ : state) {
    auto decoded = decoder.DecodeEncoded(image, "frame");
    benchmark::DoNotOptimize(decoded);
  }
}
BENCHMARK(BM_DecodeJpeg)->Name("BM_DecodeJpeg/960x540")->Unit(benchmark::kMillisecond);

// What a closed place costs for its thumbnail (core/place_thumbnail.h):
// one DCT-reduced decode, resize and encode of the chosen frame, against
// the full decode every frame pays (BM_DecodeJpeg). Arg 2: 0 = noise (the
// worst case for both), 1 = a GardensPoint day_right frame resized to the
// size (LoadFrames: synthetic-site frames without the data). Reports the
// thumbnail's bytes.
void BM_PlaceThumbnail(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0));
  const int height = static_cast<int>(state.range(1));
  std::string jpeg = NoiseJpeg(width, height);
  if (state.range(2) == 1) {
    absl::StatusOr<std::vector<std::string>> frames = bench::LoadFrames(
        std::string(TOPOS_DATA_DIR) + "/GardensPointWalking", 1, width, height, nullptr);
    if (!frames.ok() || frames->empty()) {
      state.SkipWithError("no frame");
      return;
    }
    jpeg = frames->front();
  }
  size_t bytes = 0;
  for (auto _ : state) {
    absl::StatusOr<std::string> thumbnail = MakeThumbnailJpeg(jpeg);
    if (!thumbnail.ok()) {
      state.SkipWithError(std::string(thumbnail.status().message()).c_str());
      return;
    }
    bytes = thumbnail->size();
    benchmark::DoNotOptimize(thumbnail);
  }
  state.counters["thumbnail_bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_PlaceThumbnail)
    ->ArgNames({"w", "h", "real"})
    ->Args({640, 480, 0})
    ->Args({960, 540, 0})
    ->Args({640, 480, 1})
    ->Unit(benchmark::kMillisecond);

// A real GardensPoint day frame at the given size as a quality-90 JPEG (the
// bytes BM_JpegDecode decodes); a noise JPEG when the data is absent.
std::string DayFrameJpeg(int width, int height) {
  const std::filesystem::path path =
      std::filesystem::path(TOPOS_DATA_DIR) / "GardensPointWalking" / "day_right" / "Image000.jpg";
  cv::Mat frame = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (frame.empty()) return NoiseJpeg(width, height);
  cv::resize(frame, frame, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  std::vector<uchar> bytes;
  cv::imencode(".jpg", frame, bytes, {cv::IMWRITE_JPEG_QUALITY, 90});
  return std::string(bytes.begin(), bytes.end());
}

// BM_DecodePath/<W>x<H>/server: the server's decode path (header checks,
// trailer check, decode) on the same bytes as BM_DecodePath/<W>x<H>/imdecode,
// a plain cv::imdecode(IMREAD_COLOR); their ratio is the path's overhead.
// .../full_to_working and .../reduced_to_working: the server's decode path
// and then the descriptor's shrink to the map default's 640-px working
// frame (core/working_size.h + ResizeArea, as BubbleDescriptor step 1),
// without and with the reduced-scale JPEG decode (DecodeOptions); their
// ratio is what the scaled IDCT saves a frame.
enum class DecodeMode { kServer, kImdecode, kFullToWorking, kReducedToWorking };

void BM_DecodePath(benchmark::State& state, int width, int height, DecodeMode mode) {
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  topos::v1::EncodedImage image;
  image.set_data(DayFrameJpeg(width, height));
  image.set_width(width);
  image.set_height(height);
  const server::ImageDecoder decoder(16 << 20);
  constexpr int kWorkingWidth = 640;
  const server::DecodeOptions options{mode == DecodeMode::kReducedToWorking ? kWorkingWidth : 0};
  const cv::Mat buffer(1, static_cast<int>(image.data().size()), CV_8UC1,
                       const_cast<char*>(image.data().data()));
  cv::Mat working;
  for (auto _ : state) {
    if (mode == DecodeMode::kImdecode) {
      cv::Mat decoded = cv::imdecode(buffer, cv::IMREAD_COLOR);
      benchmark::DoNotOptimize(decoded.data);
      continue;
    }
    auto decoded = decoder.DecodeEncoded(image, "frame", options);
    if (!decoded.ok()) {
      state.SkipWithError(std::string(decoded.status().message()).c_str());
      break;
    }
    if (mode == DecodeMode::kServer) {
      benchmark::DoNotOptimize(decoded->data);
      continue;
    }
    if (decoded->cols > kWorkingWidth) {
      ResizeArea(*decoded, WorkingSize(decoded->size(), kWorkingWidth), working);
    } else {
      working = *decoded;
    }
    benchmark::DoNotOptimize(working.data);
  }
  state.counters["jpeg_bytes"] = static_cast<double>(image.data().size());
  cv::setNumThreads(threads);
}

[[maybe_unused]] const bool kDecodePathRegistered = [] {
  for (const auto& [width, height] : {std::pair{640, 480}, {960, 540}, {1280, 720}, {1920, 1080}}) {
    const std::string dims = std::to_string(width) + "x" + std::to_string(height);
    std::vector<std::pair<std::string, DecodeMode>> modes = {{"server", DecodeMode::kServer},
                                                             {"imdecode", DecodeMode::kImdecode}};
    if (width >= 1280) {
      modes.push_back({"full_to_working", DecodeMode::kFullToWorking});
      modes.push_back({"reduced_to_working", DecodeMode::kReducedToWorking});
    }
    for (const auto& [name, mode] : modes) {
      benchmark::RegisterBenchmark(("BM_DecodePath/" + dims + "/" + name).c_str(), BM_DecodePath,
                                   width, height, mode)
          ->Unit(benchmark::kMicrosecond);
    }
  }
  return true;
}();

// One synced WriteBatch with a session-sized record: the cost of every
// acknowledgement.
void BM_SyncedSessionWrite(benchmark::State& state) {
  const auto dir = FreshDir("store");
  auto store = storage::MapStore::Open(dir.string(), storage::MapStoreOptions());
  if (!store.ok()) {
    state.SkipWithError(std::string(store.status().message()).c_str());
    return;
  }
  topos::v1::Map map;
  map.set_name("maps/bench");
  (void)(*store)->CreateMap("bench", map, "");
  const std::string value(static_cast<size_t>(state.range(0)), 'x');
  for (auto _ : state) {
    storage::MapWriteBatch batch;
    batch.map_id = "bench";
    batch.writes.push_back({topos::v1::RECORD_KIND_SESSION, "session", value});
    batch.sync = true;
    if (!(*store)->Write(batch).ok()) state.SkipWithError("write failed");
  }
  state.SetBytesProcessed(state.iterations() * state.range(0));
  store->reset();
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_SyncedSessionWrite)->Arg(4 << 10)->Arg(256 << 10)->Unit(benchmark::kMicrosecond);

// A whole Navigate stream of precomputed descriptors per iteration: places
// of 20 frames with 6-frame transitions, so detection, learning and synced
// commits are all in the measured path (not the descriptor itself).
void BM_NavigateDescriptors(benchmark::State& state) {
  const int frames_per_stream = static_cast<int>(state.range(0));
  const auto dir = FreshDir("server");
  server::ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.data_dir = dir.string();
  options.worker_threads = 2;
  auto server = server::ToposServer::Start(options);
  if (!server.ok()) {
    state.SkipWithError(std::string(server.status().message()).c_str());
    return;
  }
  auto stub = topos::v1::Topos::NewStub(grpc::CreateChannel(
      "127.0.0.1:" + std::to_string((*server)->port()), grpc::InsecureChannelCredentials()));
  topos::v1::Map map;
  {
    grpc::ClientContext context;
    topos::v1::CreateMapRequest request;
    request.set_map_id("bench");
    if (!stub->CreateMap(&context, request, &map).ok()) state.SkipWithError("CreateMap failed");
  }
  int stream_index = 0;
  for (auto _ : state) {
    grpc::ClientContext context;
    auto stream = stub->Navigate(&context);
    std::thread reader([&] {
      topos::v1::NavigateEvent event;
      while (stream->Read(&event)) {
      }
    });
    topos::v1::NavigateRequest open;
    open.mutable_open()->set_map(map.name());
    open.mutable_open()->set_robot_id("robot-" + std::to_string(stream_index++));
    stream->Write(open);
    for (int i = 0; i < frames_per_stream; ++i) {
      const int in_cycle = i % 26;
      const int place = in_cycle < 20 ? (stream_index * 1000 + i / 26) : -1;
      topos::v1::NavigateRequest request;
      request.mutable_frame()->set_sequence_number(i + 1);
      *request.mutable_frame()->mutable_precomputed_descriptor() =
          bench::SyntheticDescriptor(place % 50, i, map.descriptor_fingerprint());
      stream->Write(request);
    }
    stream->WritesDone();
    reader.join();
    if (!stream->Finish().ok()) state.SkipWithError("Navigate failed");
  }
  state.SetItemsProcessed(state.iterations() * frames_per_stream);
  (*server)->Shutdown();
  server->reset();
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_NavigateDescriptors)->Arg(260)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace topos
