#include "bench/lib/load_generator.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "bench/lib/synthetic_site.h"
#include "client/channel_security.h"
#include "core/bubble_descriptor.h"
#include "core/map_config.h"
#include "core/place_detector.h"
#include "grpcpp/grpcpp.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "server/image_decoder.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::bench {
namespace {

using Clock = std::chrono::steady_clock;

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
      .count();
}

double Percentile(std::vector<double>* values, double q) {
  if (values->empty()) return 0.0;
  const size_t k =
      std::min(values->size() - 1, static_cast<size_t>(q * (values->size() - 1) + 0.5));
  std::nth_element(values->begin(), values->begin() + k, values->end());
  return (*values)[k];
}

// What one stream measured; merged after the threads are joined.
struct StreamOutcome {
  int64_t sent = 0;
  int64_t results = 0;
  int64_t errors = 0;
  int64_t late = 0;
  std::map<int, int64_t> frame_error_codes;  // FrameError.code -> count
  std::vector<double> latencies_ms;
  grpc::Status status;
};

void RunStream(const LoadOptions& options, const std::vector<std::string>& jpegs,
               const std::string& map_name, int index, int width, int height,
               Clock::time_point start, Clock::time_point stop_sending, StreamOutcome* out) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      client::CreateSecureChannel(options.target, options.security, [&] {
        grpc::ChannelArguments args;
        // One connection per robot, as separate robots would have.
        args.SetInt("grpc.use_local_subchannel_pool", 1);
        args.SetMaxSendMessageSize(64 << 20);
        args.SetMaxReceiveMessageSize(64 << 20);
        return args;
      }());
  if (!channel.ok()) {  // RunLoad made one with the same options
    out->status =
        grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, std::string(channel.status().message()));
    return;
  }
  auto stub = topos::v1::Topos::NewStub(*channel);
  grpc::ClientContext context;
  // The hard bound: whatever the server does, the stream ends.
  context.set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::milliseconds(static_cast<int64_t>((options.duration_s + 60.0) * 1000.0)));
  auto stream = stub->Navigate(&context);

  // send_ns[seq] is written before Write(seq) and read once its result
  // arrives; atomics because writer and reader are different threads.
  const int n = options.frames_per_stream;
  std::unique_ptr<std::atomic<int64_t>[]> send_ns(new std::atomic<int64_t>[n + 1]);
  for (int i = 0; i <= n; ++i) send_ns[i].store(0, std::memory_order_relaxed);

  std::thread reader([&] {
    topos::v1::NavigateEvent event;
    while (stream->Read(&event)) {
      if (event.has_frame_result()) {
        const uint64_t seq = event.frame_result().sequence_number();
        const int64_t now = NowNs();
        if (seq >= 1 && seq <= static_cast<uint64_t>(n)) {
          const int64_t sent = send_ns[seq].load(std::memory_order_acquire);
          if (sent > 0) out->latencies_ms.push_back((now - sent) / 1e6);
        }
        ++out->results;
      } else if (event.has_frame_error()) {
        ++out->errors;
        ++out->frame_error_codes[event.frame_error().code()];
      }
    }
  });

  topos::v1::NavigateRequest open;
  open.mutable_open()->set_map(map_name);
  open.mutable_open()->set_robot_id(absl::StrCat("load-robot-", index));
  bool writable = stream->Write(open);
  topos::v1::NavigateRequest request;
  topos::v1::Frame* frame = request.mutable_frame();
  frame->mutable_encoded_image()->set_width(width);
  frame->mutable_encoded_image()->set_height(height);
  // Paced: frame i is due at start + phase + (i - 1) * period.
  const bool paced = options.fps > 0.0;
  const std::chrono::nanoseconds period(paced ? static_cast<int64_t>(1e9 / options.fps)
                                              : int64_t{0});
  const Clock::time_point first_due = start + period * index / options.streams;
  for (int i = 1; writable && i <= n && Clock::now() < stop_sending; ++i) {
    frame->set_sequence_number(i);
    // Streams start at different frames so a shared map sees different views.
    frame->mutable_encoded_image()->set_data(jpegs[(i - 1 + index * 7) % jpegs.size()]);
    if (paced) {
      const Clock::time_point due = first_due + period * (i - 1);
      if (due >= stop_sending) break;
      std::this_thread::sleep_until(due);
      const Clock::time_point now = Clock::now();
      if (now - due > period) ++out->late;
      send_ns[i].store(
          std::chrono::duration_cast<std::chrono::nanoseconds>(due.time_since_epoch()).count(),
          std::memory_order_release);
    } else {
      send_ns[i].store(NowNs(), std::memory_order_release);
    }
    writable = stream->Write(request);
    if (writable) ++out->sent;
  }
  stream->WritesDone();
  reader.join();
  out->status = stream->Finish();
}

// The first error any of several threads offers. Thread-safe.
class FirstError {
 public:
  void Offer(const absl::Status& status) ABSL_LOCKS_EXCLUDED(mutex_) {
    absl::MutexLock lock(&mutex_);
    if (first_.ok()) first_ = status;
  }
  absl::Status Get() const ABSL_LOCKS_EXCLUDED(mutex_) {
    absl::MutexLock lock(&mutex_);
    return first_;
  }

 private:
  mutable absl::Mutex mutex_;
  absl::Status first_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace

absl::StatusOr<topos::v1::Map> CreateBenchMap(topos::v1::Topos::Stub* stub, const std::string& id) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  topos::v1::CreateMapRequest request;
  request.set_map_id(id);
  topos::v1::Map map;
  grpc::Status status = stub->CreateMap(&context, request, &map);
  if (!status.ok()) {
    // The gRPC code carries over (UNAUTHENTICATED, ALREADY_EXISTS, ...).
    return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                        absl::StrCat("CreateMap(", id, ") failed: ", status.error_message()));
  }
  return map;
}

absl::Status LoadOptions::Validate() const {
  if (!absl::StartsWith(target, "127.0.0.1:") && !absl::StartsWith(target, "localhost:")) {
    return absl::InvalidArgumentError(
        absl::StrCat("target '", target, "' is not on 127.0.0.1 (loopback only)"));
  }
  if (streams < 1 || streams > 256) {
    return absl::InvalidArgumentError(absl::StrCat("streams is ", streams, "; 1..256 allowed"));
  }
  if (frames_per_stream < 1 || frames_per_stream > 1000000) {
    return absl::InvalidArgumentError(
        absl::StrCat("frames_per_stream is ", frames_per_stream, "; 1..1000000 allowed"));
  }
  if (!(duration_s > 0.0) || duration_s > 3600.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("duration_s is ", duration_s, "; (0, 3600] allowed"));
  }
  if (!(fps >= 0.0) || fps > 1000.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("fps is ", fps, "; 0 (as fast as accepted) or up to 1000 allowed"));
  }
  if (map_prefix.empty()) return absl::InvalidArgumentError("map_prefix is empty");
  return absl::OkStatus();
}

absl::StatusOr<LoadResult> RunLoad(const LoadOptions& options,
                                   const std::vector<std::string>& jpegs) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (jpegs.empty()) return absl::InvalidArgumentError("jpegs is empty");
  std::vector<uchar> first(jpegs[0].begin(), jpegs[0].end());
  const cv::Mat probe = cv::imdecode(first, cv::IMREAD_UNCHANGED);
  if (probe.empty()) return absl::InvalidArgumentError("jpegs[0] does not decode");

  absl::StatusOr<std::shared_ptr<grpc::Channel>> admin_channel =
      client::CreateSecureChannel(options.target, options.security);
  if (!admin_channel.ok()) return admin_channel.status();
  auto admin = topos::v1::Topos::NewStub(*admin_channel);
  std::vector<std::string> map_names;
  if (options.shared_map) {
    absl::StatusOr<topos::v1::Map> map =
        CreateBenchMap(admin.get(), absl::StrCat(options.map_prefix, "-shared"));
    if (!map.ok()) return map.status();
    map_names.assign(options.streams, map->name());
  } else {
    for (int i = 0; i < options.streams; ++i) {
      absl::StatusOr<topos::v1::Map> map =
          CreateBenchMap(admin.get(), absl::StrCat(options.map_prefix, "-", i));
      if (!map.ok()) return map.status();
      map_names.push_back(map->name());
    }
  }

  std::vector<StreamOutcome> outcomes(options.streams);
  std::vector<std::thread> threads;
  const Clock::time_point start = Clock::now();
  const Clock::time_point stop_sending =
      start + std::chrono::milliseconds(static_cast<int64_t>(options.duration_s * 1000.0));
  for (int i = 0; i < options.streams; ++i) {
    threads.emplace_back(RunStream, std::cref(options), std::cref(jpegs), map_names[i], i,
                         probe.cols, probe.rows, start, stop_sending, &outcomes[i]);
  }
  for (std::thread& t : threads) t.join();
  LoadResult result;
  result.wall_s = std::chrono::duration<double>(Clock::now() - start).count();

  std::vector<double> latencies;
  for (StreamOutcome& o : outcomes) {
    result.frames_sent += o.sent;
    result.frame_results += o.results;
    result.frame_errors += o.errors;
    result.late_frames += o.late;
    latencies.insert(latencies.end(), o.latencies_ms.begin(), o.latencies_ms.end());
    // gRPC and absl share the canonical code numbers (google.rpc.Code).
    for (const auto& [code, count] : o.frame_error_codes) {
      result.errors_by_code[absl::StatusCodeToString(static_cast<absl::StatusCode>(code))] += count;
    }
    if (!o.status.ok()) {
      ++result.errors_by_code[absl::StatusCodeToString(
          static_cast<absl::StatusCode>(o.status.error_code()))];
      if (result.failed_streams++ == 0) {
        result.first_failure =
            absl::StrCat("code ", o.status.error_code(), ": ", o.status.error_message());
      }
    }
  }
  result.frames_per_s = result.wall_s > 0 ? result.frame_results / result.wall_s : 0.0;
  result.latency_p50_ms = Percentile(&latencies, 0.50);
  result.latency_p95_ms = Percentile(&latencies, 0.95);
  result.latency_p99_ms = Percentile(&latencies, 0.99);
  result.latency_max_ms = Percentile(&latencies, 1.0);
  return result;
}

absl::StatusOr<PipelineResult> RunInProcessPipeline(const std::vector<std::string>& jpegs,
                                                    int threads, int streams, int frames_per_stream,
                                                    double duration_s) {
  if (jpegs.empty()) return absl::InvalidArgumentError("jpegs is empty");
  if (threads < 1 || threads > 256) {
    return absl::InvalidArgumentError(absl::StrCat("threads is ", threads, "; 1..256 allowed"));
  }
  if (streams < 1 || frames_per_stream < 1) {
    return absl::InvalidArgumentError("streams and frames_per_stream must be >= 1");
  }
  // The defaults a server map gets from an empty MapConfig.
  absl::StatusOr<PipelineOptions> settings = ResolveMapConfig(topos::v1::MapConfig());
  if (!settings.ok()) return settings.status();
  absl::StatusOr<std::unique_ptr<BubbleDescriptor>> extractor =
      BubbleDescriptor::Create(settings->descriptor);
  if (!extractor.ok()) return extractor.status();
  const server::ImageDecoder decoder(64LL << 20);
  std::vector<uchar> first(jpegs[0].begin(), jpegs[0].end());
  const cv::Mat probe = cv::imdecode(first, cv::IMREAD_UNCHANGED);
  if (probe.empty()) return absl::InvalidArgumentError("jpegs[0] does not decode");

  std::atomic<int> next_stream{0};
  std::atomic<int64_t> done{0};
  FirstError first_error;
  const Clock::time_point start = Clock::now();
  const Clock::time_point deadline =
      start + std::chrono::milliseconds(static_cast<int64_t>(duration_s * 1000.0));
  // A thread takes whole streams, as a server session does: the stream's
  // frames in order through one detector, then Finish() (places stay as long
  // as a real stream's, so closing them costs what it costs the server).
  auto work = [&] {
    topos::v1::EncodedImage image;
    image.set_width(probe.cols);
    image.set_height(probe.rows);
    FrameFeatures features;
    for (int s = next_stream++; s < streams && Clock::now() < deadline; s = next_stream++) {
      absl::StatusOr<PlaceDetector> detector = PlaceDetector::Create(settings->detector);
      absl::Status status = detector.status();
      for (int i = 1; status.ok() && i <= frames_per_stream && Clock::now() < deadline; ++i) {
        // The frames RunLoad's stream `s` sends.
        image.set_data(jpegs[(i - 1 + s * 7) % jpegs.size()]);
        absl::StatusOr<cv::Mat> pixels = decoder.DecodeEncoded(image, "frame");
        status = pixels.status();
        if (status.ok()) status = (*extractor)->Compute(*pixels, &features);
        if (status.ok()) status = detector->Push(static_cast<uint64_t>(i), features).status();
        if (status.ok()) ++done;
      }
      if (status.ok()) detector->Finish();
      if (!status.ok()) {
        first_error.Offer(status);
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(work);
  for (std::thread& t : pool) t.join();
  if (absl::Status error = first_error.Get(); !error.ok()) return error;
  PipelineResult result;
  result.frames = done.load();
  result.wall_s = std::chrono::duration<double>(Clock::now() - start).count();
  result.frames_per_s = result.wall_s > 0 ? result.frames / result.wall_s : 0.0;
  return result;
}

absl::StatusOr<std::vector<std::string>> LoadFrames(const std::string& gardens_point_dir, int count,
                                                    int width, int height, std::string* source) {
  if (count < 1 || width < 16 || height < 16) {
    return absl::InvalidArgumentError("count >= 1 and a size of at least 16 x 16 are required");
  }
  std::vector<std::filesystem::path> files;
  const std::filesystem::path day = std::filesystem::path(gardens_point_dir) / "day_right";
  std::error_code ec;
  if (!gardens_point_dir.empty() && std::filesystem::is_directory(day, ec)) {
    for (const auto& entry : std::filesystem::directory_iterator(day, ec)) {
      const std::string ext = entry.path().extension().string();
      if (ext == ".jpg" || ext == ".png") files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
  }
  std::vector<std::string> jpegs;
  auto encode = [&](const cv::Mat& bgr) -> absl::Status {
    cv::Mat sized;
    cv::resize(bgr, sized, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    std::vector<uchar> bytes;
    if (!cv::imencode(".jpg", sized, bytes)) return absl::InternalError("JPEG encoding failed");
    jpegs.emplace_back(bytes.begin(), bytes.end());
    return absl::OkStatus();
  };
  if (!files.empty()) {
    for (int i = 0; i < count && i < static_cast<int>(files.size()); ++i) {
      const cv::Mat bgr = cv::imread(files[i].string(), cv::IMREAD_COLOR);
      if (bgr.empty()) return absl::DataLossError(absl::StrCat("cannot read ", files[i].string()));
      if (absl::Status s = encode(bgr); !s.ok()) return s;
    }
    if (source != nullptr) {
      *source = absl::StrCat("GardensPoint day_right (", jpegs.size(), " frames, resized to ",
                             width, "x", height, ")");
    }
    return jpegs;
  }
  SiteOptions site_options;
  site_options.frames = count;
  site_options.width = width;
  site_options.height = height;
  absl::StatusOr<SyntheticSite> site = SyntheticSite::Create(site_options);
  if (!site.ok()) return site.status();
  for (int i = 0; i < site->frame_count(); ++i) {
    absl::StatusOr<cv::Mat> bgr = site->Render(i);
    if (!bgr.ok()) return bgr.status();
    if (absl::Status s = encode(*bgr); !s.ok()) return s;
  }
  if (source != nullptr) {
    *source = absl::StrCat("synthetic site, cloudy (", jpegs.size(), " frames, ", width, "x",
                           height, ")");
  }
  return jpegs;
}

absl::StatusOr<ProcessUsage> ReadProcessUsage(int pid) {
  if (pid <= 0) return absl::InvalidArgumentError(absl::StrCat("pid is ", pid));
  ProcessUsage usage;
  std::ifstream stat_file(absl::StrCat("/proc/", pid, "/stat"));
  std::string stat((std::istreambuf_iterator<char>(stat_file)), std::istreambuf_iterator<char>());
  // The command name (field 2) may hold spaces; fields are counted after ')'.
  const size_t paren = stat.rfind(')');
  if (paren == std::string::npos) {
    return absl::NotFoundError(absl::StrCat("/proc/", pid, "/stat is unreadable"));
  }
  std::istringstream fields(stat.substr(paren + 2));
  std::string field;
  uint64_t utime = 0, stime = 0;
  // After ')': state is field 3; utime is field 14, stime field 15.
  for (int i = 3; i <= 15 && fields >> field; ++i) {
    if (i == 14 && !absl::SimpleAtoi(field, &utime)) return absl::DataLossError("bad utime");
    if (i == 15 && !absl::SimpleAtoi(field, &stime)) return absl::DataLossError("bad stime");
  }
  const double ticks = static_cast<double>(::sysconf(_SC_CLK_TCK));
  usage.cpu_s = (utime + stime) / ticks;
  std::ifstream status_file(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(status_file, line)) {
    long long kb = 0;
    if (std::sscanf(line.c_str(), "VmRSS: %lld", &kb) == 1) usage.rss_kb = kb;
    if (std::sscanf(line.c_str(), "VmHWM: %lld", &kb) == 1) usage.peak_rss_kb = kb;
  }
  return usage;
}

}  // namespace topos::bench
