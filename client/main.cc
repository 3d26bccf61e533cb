// topos-client: bridges a robot camera to a Topos server.
//
//   topos-client --server 127.0.0.1:50051 --map lab --robot r1 --images DIR
//   topos-client --server ... --map lab --robot r1 --video FILE|/dev/video0
//
// Creates the map when it does not exist, streams the frames through one
// Navigate session (reconnecting and re-sending on dropped connections) and
// prints one line per event.
#include <chrono>
#include <iostream>
#include <string>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "client/frame_source.h"
#include "client/navigation_client.h"

namespace {

constexpr char kUsage[] =
    "usage: topos-client --map ID --robot ID (--images DIR | --video FILE|DEVICE)\n"
    "                    [--server HOST:PORT] [--max-frames N] [--rate FPS]\n"
    "                    [--jpeg-quality Q] [--quiet]\n";

struct Flags {
  std::string server = "127.0.0.1:50051";
  std::string map;
  std::string robot;
  std::string images;
  std::string video;
  long max_frames = -1;
  double rate = 0;  // frames per second; 0 = as fast as the server takes them
  int jpeg_quality = 90;
  bool quiet = false;
};

bool ParseFlags(int argc, char** argv, Flags* f, std::string* error) {
  for (int i = 1; i < argc; ++i) {
    std::string flag = argv[i];
    if (flag == "--quiet") {
      f->quiet = true;
      continue;
    }
    if (i + 1 >= argc) {
      *error = flag + " needs a value";
      return false;
    }
    std::string value = argv[++i];
    if (flag == "--server") f->server = value;
    else if (flag == "--map") f->map = value;
    else if (flag == "--robot") f->robot = value;
    else if (flag == "--images") f->images = value;
    else if (flag == "--video") f->video = value;
    else if (flag == "--max-frames") {
      if (!absl::SimpleAtoi(value, &f->max_frames)) { *error = "--max-frames: not a number"; return false; }
    } else if (flag == "--rate") {
      if (!absl::SimpleAtod(value, &f->rate) || f->rate < 0) { *error = "--rate: not a rate"; return false; }
    } else if (flag == "--jpeg-quality") {
      if (!absl::SimpleAtoi(value, &f->jpeg_quality)) { *error = "--jpeg-quality: not a number"; return false; }
    } else {
      *error = "unknown flag " + flag;
      return false;
    }
  }
  if (f->map.empty() || f->robot.empty()) {
    *error = "--map and --robot are required";
    return false;
  }
  if (f->images.empty() == f->video.empty()) {
    *error = "give exactly one of --images and --video";
    return false;
  }
  return true;
}

void PrintEvent(const topos::v1::NavigateEvent& e, bool quiet) {
  using topos::v1::NavigateEvent;
  switch (e.event_case()) {
    case NavigateEvent::kSessionOpened:
      std::cout << "session " << e.session_opened().session()
                << (e.session_opened().resumed() ? " resumed" : " opened") << "\n";
      break;
    case NavigateEvent::kFrameResult:
      if (!quiet) {
        const auto& r = e.frame_result();
        std::cout << "frame " << r.sequence_number() << " "
                  << topos::v1::FrameStatus_Name(r.status()) << " kappa=" << r.intensity_distance()
                  << "/" << r.hue_distance() << "\n";
      }
      break;
    case NavigateEvent::kPlaceDetected: {
      const auto& p = e.place_detected();
      std::cout << "DETECTED frames " << p.first_sequence_number() << ".."
                << p.last_sequence_number() << " (" << p.frame_count() << " frames, "
                << p.subplaces_size() << " subplaces)\n";
      break;
    }
    case NavigateEvent::kPlaceRecognized:
      std::cout << "RECOGNISED " << e.place_recognized().place() << " subplace "
                << e.place_recognized().subplace_index() << " score "
                << e.place_recognized().score() << "\n";
      break;
    case NavigateEvent::kPlaceLearned:
      std::cout << "LEARNED " << e.place_learned().place() << " (score "
                << e.place_learned().score() << ")\n";
      break;
    case NavigateEvent::kFrameError:
      std::cout << "error frame " << e.frame_error().sequence_number() << ": "
                << e.frame_error().message() << "\n";
      break;
    default:
      break;
  }
  std::cout.flush();
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  std::string error;
  if (!ParseFlags(argc, argv, &flags, &error)) {
    std::cerr << "topos-client: " << error << "\n" << kUsage;
    return 2;
  }
  auto source = flags.images.empty() ? topos::client::OpenVideo(flags.video, flags.jpeg_quality)
                                     : topos::client::OpenImageFolder(flags.images);
  if (!source.ok()) {
    std::cerr << "topos-client: " << source.status().message() << "\n";
    return 1;
  }
  auto client = topos::client::NavigationClient::Create(flags.server);
  if (!client.ok()) {
    std::cerr << "topos-client: " << client.status().message() << "\n";
    return 1;
  }
  auto map = (*client)->GetOrCreateMap(flags.map, topos::v1::MapConfig());
  if (!map.ok()) {
    std::cerr << "topos-client: map " << flags.map << ": " << map.status() << "\n";
    return 1;
  }
  auto session = (*client)->OpenSession(
      flags.map, flags.robot, [&](const topos::v1::NavigateEvent& e) { PrintEvent(e, flags.quiet); });
  if (!session.ok()) {
    std::cerr << "topos-client: cannot open session: " << session.status() << "\n";
    return 1;
  }
  const auto period = flags.rate > 0 ? std::chrono::duration<double>(1.0 / flags.rate)
                                     : std::chrono::duration<double>(0);
  auto next = std::chrono::steady_clock::now();
  uint64_t sequence = 0;
  for (long n = 0; flags.max_frames < 0 || n < flags.max_frames; ++n) {
    auto frame = (*source)->Next();
    if (absl::IsOutOfRange(frame.status())) break;
    if (!frame.ok()) {
      std::cerr << "topos-client: skipping a frame: " << frame.status().message() << "\n";
      continue;
    }
    topos::v1::Frame msg;
    msg.set_sequence_number(++sequence);
    auto now = std::chrono::system_clock::now().time_since_epoch();
    msg.mutable_capture_time()->set_seconds(std::chrono::duration_cast<std::chrono::seconds>(now).count());
    msg.mutable_encoded_image()->set_data(std::move(frame->data));
    msg.mutable_encoded_image()->set_width(frame->width);
    msg.mutable_encoded_image()->set_height(frame->height);
    absl::Status s = (*session)->Send(msg);
    if (!s.ok()) {
      std::cerr << "topos-client: " << s << "\n";
      return 1;
    }
    if (period.count() > 0) {
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      std::this_thread::sleep_until(next);
    }
  }
  absl::Status s = (*session)->Finish();
  std::cout << "sent " << sequence << " frames, acknowledged up to "
            << (*session)->last_acknowledged() << ", reconnects " << (*session)->reconnects()
            << "\n";
  if (!s.ok()) {
    std::cerr << "topos-client: stream ended: " << s << "\n";
    return 1;
  }
  return 0;
}
