#include "bench/lib/stalled_readers.h"

#include <atomic>
#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "bench/lib/load_generator.h"
#include "grpcpp/grpcpp.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::bench {
namespace {

struct StreamState {
  grpc::ClientContext context;
  std::atomic<int64_t> frames{0};
  std::atomic<bool> opened{false};
};

}  // namespace

absl::Status StallOptions::Validate() const {
  if (!absl::StartsWith(target, "127.0.0.1:") && !absl::StartsWith(target, "localhost:")) {
    return absl::InvalidArgumentError(
        absl::StrCat("target '", target, "' is not on 127.0.0.1 (loopback only)"));
  }
  if (streams < 1 || streams > 256) {
    return absl::InvalidArgumentError(absl::StrCat("streams is ", streams, "; 1..256 allowed"));
  }
  if (frame_bytes < 1024 || frame_bytes > (8 << 20)) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame_bytes is ", frame_bytes, "; 1024..8 MiB allowed"));
  }
  if (!(hold_s > 0.0) || hold_s > 3600.0) {
    return absl::InvalidArgumentError(absl::StrCat("hold_s is ", hold_s, "; (0, 3600] allowed"));
  }
  if (map_prefix.empty()) return absl::InvalidArgumentError("map_prefix is empty");
  return absl::OkStatus();
}

std::string PaddedJpeg(int width, int height, int bytes) {
  cv::Mat image(height, width, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  std::vector<uchar> encoded;
  cv::imencode(".jpg", image, encoded);
  std::string jpeg(encoded.begin(), encoded.end());
  // After SOI (FF D8): COM segments (FF FE, a big-endian length that counts
  // itself, at most 65535) until the frame has `bytes` bytes.
  std::string padding;
  int64_t missing = static_cast<int64_t>(bytes) - static_cast<int64_t>(jpeg.size());
  while (missing >= 5) {
    const int payload = static_cast<int>(std::min<int64_t>(missing - 4, 65533));
    const int length = payload + 2;
    padding += "\xFF\xFE";
    padding.push_back(static_cast<char>(length >> 8));
    padding.push_back(static_cast<char>(length & 0xFF));
    padding.append(payload, ' ');
    missing -= payload + 4;
  }
  jpeg.insert(2, padding);
  return jpeg;
}

absl::StatusOr<StallResult> RunStalledReaders(const StallOptions& options,
                                              const std::function<void()>& measure) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  constexpr int kWidth = 160, kHeight = 120;
  const std::string jpeg = PaddedJpeg(kWidth, kHeight, options.frame_bytes);

  auto admin = topos::v1::Topos::NewStub(
      grpc::CreateChannel(options.target, grpc::InsecureChannelCredentials()));
  std::vector<std::string> maps;
  for (int i = 0; i < options.streams; ++i) {
    absl::StatusOr<topos::v1::Map> map =
        CreateBenchMap(admin.get(), absl::StrCat(options.map_prefix, "-", i));
    if (!map.ok()) return map.status();
    maps.push_back(map->name());
  }

  std::vector<std::unique_ptr<StreamState>> states;
  for (int i = 0; i < options.streams; ++i) states.push_back(std::make_unique<StreamState>());
  absl::Mutex mutex;
  StallResult result;
  std::vector<std::thread> threads;
  for (int i = 0; i < options.streams; ++i) {
    threads.emplace_back([&, i] {
      StreamState& state = *states[i];
      grpc::ChannelArguments args;
      args.SetInt("grpc.use_local_subchannel_pool", 1);  // one connection per robot
      args.SetMaxSendMessageSize(64 << 20);
      auto stub = topos::v1::Topos::NewStub(
          grpc::CreateCustomChannel(options.target, grpc::InsecureChannelCredentials(), args));
      state.context.set_deadline(
          std::chrono::system_clock::now() +
          std::chrono::milliseconds(static_cast<int64_t>((options.hold_s + 120.0) * 1000.0)));
      auto stream = stub->Navigate(&state.context);
      topos::v1::NavigateRequest open;
      open.mutable_open()->set_map(maps[i]);
      open.mutable_open()->set_robot_id(absl::StrCat("stalled-robot-", i));
      bool writable = stream->Write(open);
      state.opened = writable;
      topos::v1::NavigateRequest request;
      topos::v1::Frame* frame = request.mutable_frame();
      frame->mutable_encoded_image()->set_width(kWidth);
      frame->mutable_encoded_image()->set_height(kHeight);
      frame->mutable_encoded_image()->set_data(jpeg);
      // Write blocks once the server's flow control stops taking frames;
      // the cancel at the end of the run releases it.
      for (uint64_t seq = 1; writable; ++seq) {
        frame->set_sequence_number(seq);
        writable = stream->Write(request);
        if (writable) ++state.frames;
      }
      const grpc::Status status = stream->Finish();
      if (status.error_code() != grpc::StatusCode::CANCELLED) {
        absl::MutexLock lock(&mutex);
        if (result.ended_early++ == 0) {
          result.first_end = absl::StrCat(status.error_code(), ": ", status.error_message());
        }
      }
    });
  }
  std::this_thread::sleep_for(
      std::chrono::milliseconds(static_cast<int64_t>(options.hold_s * 1000.0)));
  measure();
  for (auto& state : states) state->context.TryCancel();
  for (auto& thread : threads) thread.join();
  for (auto& state : states) {
    result.streams_opened += state->opened ? 1 : 0;
    result.frames_written += state->frames;
  }
  result.bytes_written = result.frames_written * static_cast<int64_t>(jpeg.size());
  return result;
}

}  // namespace topos::bench
