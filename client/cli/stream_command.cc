// topos-client stream: a camera, video or image folder streamed into a map.
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "client/cli/commands.h"
#include "client/cli/event_log.h"
#include "client/cli/ground_truth.h"
#include "client/frame_encoder.h"
#include "client/frame_feed.h"
#include "client/frame_source.h"
#include "client/robot_descriptor.h"

namespace topos::client::cli {
namespace {

struct StreamFlags {
  std::string map;
  std::string robot;
  std::string images, video, camera;
  double rate = 0;     // frames per second; 0 = as fast as the server takes them
  std::string resize;  // "W" or "WxH"
  int jpeg_quality = 90;
  int64_t max_frames = -1;
  int queue = 8;
  std::string policy;  // "block" | "drop-oldest"; default by source
  int window = 256;
  std::string ground_truth;
  int tolerance = 2;
  std::vector<std::string> references;  // ROBOT=FOLDER
  std::string events_out;
  bool no_create = false;
  bool descriptors = false;
};

absl::Status ParseResize(const std::string& text, EncoderOptions* options) {
  if (text.empty()) return absl::OkStatus();
  std::vector<std::string> parts = absl::StrSplit(text, 'x');
  if (parts.size() > 2 || !absl::SimpleAtoi(parts[0], &options->resize_width) ||
      options->resize_width <= 0 ||
      (parts.size() == 2 &&
       (!absl::SimpleAtoi(parts[1], &options->resize_height) || options->resize_height <= 0))) {
    return absl::InvalidArgumentError(
        absl::StrCat("--resize ", text, ": expected WIDTH or WIDTHxHEIGHT, e.g. 640 or 640x480"));
  }
  return absl::OkStatus();
}

// Everything the event callback touches, outlived by the stream.
struct Collected {
  absl::Mutex mu;
  std::vector<v1::NavigateEvent> events ABSL_GUARDED_BY(mu);
};

int RunStream(const GlobalOptions& global, const StreamFlags& f) {
  const std::string map_id = MapIdArg(f.map);
  EncoderOptions encoder_options;
  encoder_options.jpeg_quality = f.jpeg_quality;
  if (absl::Status s = ParseResize(f.resize, &encoder_options); !s.ok()) {
    return UsageError(std::string(s.message()));
  }
  if (absl::Status s = encoder_options.Validate(); !s.ok()) {
    return UsageError(std::string(s.message()));
  }
  std::map<std::string, std::string> references;
  for (const std::string& r : f.references) {
    std::vector<std::string> kv = absl::StrSplit(r, absl::MaxSplits('=', 1));
    if (kv.size() != 2 || kv[0].empty() || kv[1].empty()) {
      return UsageError(absl::StrCat("--reference ", r, ": expected ROBOT=FOLDER"));
    }
    references[kv[0]] = kv[1];
  }
  if (f.ground_truth.empty() && !references.empty()) {
    return UsageError("--reference only makes sense with --ground-truth");
  }

  // The source first: a camera that does not open needs no server.
  absl::StatusOr<std::unique_ptr<FrameSource>> source =
      !f.images.empty() ? OpenImageFolder(f.images)
      : !f.video.empty()
          ? OpenVideo(f.video)
          : OpenCamera(f.camera, encoder_options.resize_width, encoder_options.resize_height);
  if (!source.ok()) {
    if (absl::IsInvalidArgument(source.status()))
      return UsageError(std::string(source.status().message()));
    std::cerr << "topos-client: " << source.status().message() << std::endl;
    return kExitSourceUnreadable;
  }
  const bool live = !f.camera.empty();
  const FeedPolicy policy = f.policy.empty() ? (live ? FeedPolicy::kDropOldest : FeedPolicy::kBlock)
                            : f.policy == "block" ? FeedPolicy::kBlock
                                                  : FeedPolicy::kDropOldest;

  ClientOptions client_options;
  client_options.rpc_timeout =
      std::chrono::milliseconds(static_cast<int64_t>(global.timeout_seconds * 1000));
  client_options.connect_timeout =
      std::chrono::milliseconds(static_cast<int64_t>(global.connect_timeout_seconds * 1000));
  client_options.max_unacknowledged_frames = f.window;
  client_options.security = global.security;
  absl::StatusOr<std::unique_ptr<NavigationClient>> client =
      NavigationClient::Create(global.servers, client_options);
  if (!client.ok()) return UsageError(std::string(client.status().message()));

  absl::StatusOr<v1::Map> map =
      f.no_create ? (*client)->GetMap(map_id) : (*client)->GetOrCreateMap(map_id, v1::MapConfig());
  if (!map.ok()) return Fail(absl::StrCat("map ", map_id), map.status());
  if (f.descriptors) {
    // The map's own descriptor, computed here: only the descriptor crosses
    // the link. A build whose descriptors differ from the map's is told
    // now, not by a refusal of every frame.
    absl::StatusOr<RobotDescriptor> descriptor = RobotDescriptor::ForMap(*map);
    if (!descriptor.ok()) {
      return Fail(absl::StrCat("--descriptors: map ", map_id), descriptor.status());
    }
    encoder_options.describe = [d = *std::move(descriptor)](const cv::Mat& pixels) {
      return d.Describe(pixels);
    };
  }
  const FrameEncoder encoder(encoder_options);

  std::optional<GroundTruthScore> score;
  if (!f.ground_truth.empty()) {
    GroundTruthOptions g;
    g.ground_truth = f.ground_truth;
    g.tolerance = f.tolerance;
    g.folder = f.images;
    g.references = references;
    absl::StatusOr<GroundTruthScore> prepared = GroundTruthScore::Prepare(g, client->get(), map_id);
    if (!prepared.ok()) {
      if (absl::IsInvalidArgument(prepared.status())) {
        return UsageError(std::string(prepared.status().message()));
      }
      return Fail("--ground-truth", prepared.status());
    }
    score = *std::move(prepared);
  }
  std::ofstream events_out;
  if (!f.events_out.empty()) {
    events_out.open(f.events_out, std::ios::trunc);
    if (!events_out) {
      std::cerr << "topos-client: --events-out: cannot write " << f.events_out << std::endl;
      return kExitSourceUnreadable;
    }
  }

  const int64_t total =
      f.max_frames >= 0 && ((*source)->size() < 0 || f.max_frames < (*source)->size())
          ? f.max_frames
          : (*source)->size();
  EventLog log(global, &std::cout, total, /*show_robot=*/false);
  log.Note(absl::StrCat("streaming ",
                        !f.images.empty()  ? f.images
                        : !f.video.empty() ? f.video
                                           : f.camera,
                        total > 0 ? absl::StrCat(" (", total, " frames)") : std::string(),
                        " into maps/", map_id, " as robot ", f.robot, " on ",
                        (*client)->targets()));
  Collected collected;
  auto session = (*client)->OpenSession(map_id, f.robot, [&](const v1::NavigateEvent& e) {
    log.OnEvent(e);
    absl::MutexLock lock(&collected.mu);
    if (score.has_value()) collected.events.push_back(e);
    if (events_out.is_open()) events_out << ToJsonLine(e) << '\n';
  });
  if (!session.ok())
    return Fail(absl::StrCat("map ", map_id, ": cannot open a session"), session.status());
  FeedOptions feed_options;
  feed_options.capacity = f.queue;
  feed_options.policy = policy;
  absl::StatusOr<std::unique_ptr<FrameFeed>> feed =
      FrameFeed::Start(*std::move(session), feed_options);
  if (!feed.ok()) return UsageError(std::string(feed.status().message()));

  InstallInterruptHandler();
  const auto period =
      f.rate > 0 ? std::chrono::duration<double>(1.0 / f.rate) : std::chrono::duration<double>(0);
  auto next = std::chrono::steady_clock::now();
  uint64_t sequence = 0;
  absl::Status failed = absl::OkStatus();
  int unreadable = 0;
  for (int64_t n = 0; (f.max_frames < 0 || n < f.max_frames) && !Interrupted(); ++n) {
    absl::StatusOr<SourceFrame> frame = (*source)->Next();
    if (absl::IsOutOfRange(frame.status())) break;
    v1::Frame msg;
    absl::Status encoded = frame.ok() ? encoder.Encode(*std::move(frame), &msg) : frame.status();
    if (!encoded.ok()) {
      ++unreadable;
      log.Note(absl::StrCat("skipping a frame: ", encoded.message()));
      continue;
    }
    msg.set_sequence_number(++sequence);
    const auto now = std::chrono::system_clock::now().time_since_epoch();
    msg.mutable_capture_time()->set_seconds(
        std::chrono::duration_cast<std::chrono::seconds>(now).count());
    msg.mutable_capture_time()->set_nanos(static_cast<int32_t>(
        std::chrono::duration_cast<std::chrono::nanoseconds>(now).count() % 1000000000));
    const int64_t bytes = static_cast<int64_t>(msg.ByteSizeLong());
    failed = (*feed)->Push(std::move(msg));
    if (!failed.ok()) break;
    log.OnFrameSent(bytes);
    if (period.count() > 0) {
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      std::this_thread::sleep_until(next);
    }
  }
  absl::Status closed = (*feed)->Close();
  if (failed.ok()) failed = closed;
  std::string extra_lines, extra_json;
  if (failed.ok() && score.has_value()) {
    absl::MutexLock lock(&collected.mu);
    if (absl::Status s = score->Score(collected.events); !s.ok()) return Fail("--ground-truth", s);
    extra_lines = score->lines();
    extra_json = score->json();
  }
  log.PrintSummary((*feed)->session().reconnects(), (*feed)->dropped(), extra_lines, extra_json);
  if (!failed.ok()) return Fail(absl::StrCat("stream into maps/", map_id), failed);
  if (Interrupted()) return kExitInterrupted;
  if (sequence == 0 && unreadable > 0) {
    std::cerr << "topos-client: no frame of the source could be read" << std::endl;
    return kExitSourceUnreadable;
  }
  return kExitOk;
}

}  // namespace

void AddStreamCommand(CLI::App& app, const GlobalOptions& global, int* exit_code) {
  auto flags = std::make_shared<StreamFlags>();
  CLI::App* cmd = app.add_subcommand(
      "stream", "Stream a camera, a video or an image folder into a map, printing place events");
  cmd->footer(
      "Creates the map when it does not exist. Prints a line per place event (frames with -v),\n"
      "a progress bar on a terminal for folders and files, and a closing summary.\n"
      "Example: topos-client stream --map lab --robot r1 --images day_right\n"
      "         topos-client stream --map lab --robot r1 --camera /dev/video0 --rate 5");
  cmd->add_option("--map", flags->map, "Map id (created if missing)")->required();
  cmd->add_option("--robot", flags->robot, "This robot's id, [A-Za-z0-9._-]{1,64}")->required();
  auto* sources = cmd->add_option_group("source", "Where the frames come from (exactly one)");
  sources->add_option("--images", flags->images, "Folder of JPEG/PNG frames, in name order");
  sources->add_option("--video", flags->video,
                      "Video file or network stream URL (http://, rtsp://)");
  sources->add_option("--camera", flags->camera, "V4L2 camera: /dev/videoN or N");
  sources->require_option(1);
  cmd->add_option("--rate", flags->rate,
                  "Frames per second to send (0 = as fast as the server takes them)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--resize", flags->resize,
                  "Resize frames to WIDTH or WIDTHxHEIGHT before sending");
  cmd->add_option("--jpeg-quality", flags->jpeg_quality, "JPEG quality of re-encoded frames")
      ->check(CLI::Range(1, 100));
  cmd->add_option("--max-frames", flags->max_frames, "Stop after N frames")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--queue", flags->queue, "Frames the camera may queue ahead of the network")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--queue-policy", flags->policy,
                  "When the queue is full: block (default for folders and files) or "
                  "drop-oldest (default for cameras)")
      ->check(CLI::IsMember({"block", "drop-oldest"}));
  cmd->add_option("--window", flags->window, "Frames kept unacknowledged for re-sending")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--ground-truth", flags->ground_truth,
                  "Score recognitions: a correspondence CSV (columns named after the folders) or "
                  "'index' (frame i is the same spot in every traversal)");
  cmd->add_option("--tolerance", flags->tolerance, "Ground-truth frame tolerance")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--reference", flags->references,
                  "ROBOT=FOLDER: the folder an earlier robot streamed into the map (ground truth)");
  cmd->add_option("--events-out", flags->events_out,
                  "Also write every event as a JSON line to FILE");
  cmd->add_flag("--no-create", flags->no_create, "Fail when the map does not exist");
  cmd->add_flag("--descriptors", flags->descriptors,
                "Compute the map's descriptor here and send it instead of the image (thin "
                "links: ~5 KB a frame instead of a JPEG); the map's config comes from the server");
  cmd->callback([&global, flags, exit_code] { *exit_code = RunStream(global, *flags); });
}

}  // namespace topos::client::cli
