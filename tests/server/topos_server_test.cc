// The server over real loopback gRPC, with a real RocksDB in a scratch
// directory.
#include "server/topos_server.h"

#include <chrono>
#include <fstream>
#include <iterator>
#include <set>
#include <thread>

#include "google/protobuf/util/message_differencer.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "prometheus/registry.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/health_check.h"
#include "tests/support/loopback_server.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

class ToposServerTest : public LoopbackServerTest {
 protected:
  void TearDown() override { server_.reset(); }

  void Start() { StartServer(LoopbackOptions(data_dir())); }
  void Restart() {
    server_->Shutdown();
    server_.reset();
    Start();
  }

  topos::v1::Map CreateMap(const std::string& id) {
    grpc::ClientContext context;
    topos::v1::CreateMapRequest request;
    request.set_map_id(id);
    request.mutable_map()->set_display_name("test " + id);
    topos::v1::Map map;
    grpc::Status status = stub_->CreateMap(&context, request, &map);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return map;
  }

  grpc::Status GetMap(const std::string& name, topos::v1::Map* map = nullptr) {
    grpc::ClientContext context;
    topos::v1::GetMapRequest request;
    request.set_name(name);
    topos::v1::Map ignored;
    return stub_->GetMap(&context, request, map != nullptr ? map : &ignored);
  }

  std::vector<topos::v1::Place> ListAllPlaces(const std::string& map) {
    std::vector<topos::v1::Place> places;
    std::string token;
    do {
      grpc::ClientContext context;
      topos::v1::ListPlacesRequest request;
      request.set_parent(map);
      request.set_page_size(2);
      request.set_page_token(token);
      topos::v1::ListPlacesResponse response;
      grpc::Status status = stub_->ListPlaces(&context, request, &response);
      EXPECT_TRUE(status.ok()) << status.error_message();
      if (!status.ok()) break;
      places.insert(places.end(), response.places().begin(), response.places().end());
      token = response.next_page_token();
    } while (!token.empty());
    return places;
  }

  topos::v1::RecognizeResponse Recognize(const std::string& map,
                                         const std::vector<topos::v1::Frame>& frames) {
    grpc::ClientContext context;
    topos::v1::RecognizeRequest request;
    request.set_map(map);
    for (const auto& frame : frames) *request.add_frames() = frame;
    topos::v1::RecognizeResponse response;
    grpc::Status status = stub_->Recognize(&context, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response;
  }
};

TEST_F(ToposServerTest, HealthIsServing) {
  EXPECT_EQ(HealthStatus(server_->port()), "SERVING");
}

TEST_F(ToposServerTest, MapCrudAndPagination) {
  for (const char* id : {"echo", "alpha", "delta", "bravo", "charlie"}) CreateMap(id);

  std::vector<std::string> names;
  std::string token;
  int pages = 0;
  do {
    grpc::ClientContext context;
    topos::v1::ListMapsRequest request;
    request.set_page_size(2);
    request.set_page_token(token);
    topos::v1::ListMapsResponse response;
    ASSERT_TRUE(stub_->ListMaps(&context, request, &response).ok());
    for (const auto& map : response.maps()) names.push_back(map.name());
    token = response.next_page_token();
    ++pages;
  } while (!token.empty());
  EXPECT_EQ(pages, 3);
  EXPECT_EQ(names, (std::vector<std::string>{"maps/alpha", "maps/bravo", "maps/charlie",
                                             "maps/delta", "maps/echo"}));

  topos::v1::Map got;
  ASSERT_TRUE(GetMap("maps/bravo", &got).ok());
  EXPECT_EQ(got.display_name(), "test bravo");
  EXPECT_NE(got.descriptor_fingerprint(), 0u);
  EXPECT_TRUE(got.config().detector().has_min_place_frames()) << "config stored resolved";

  {
    grpc::ClientContext context;
    topos::v1::DeleteMapRequest request;
    request.set_name("maps/bravo");
    topos::v1::DeleteMapResponse response;
    ASSERT_TRUE(stub_->DeleteMap(&context, request, &response).ok());
  }
  EXPECT_EQ(GetMap("maps/bravo").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(GetMap("bravo").error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  grpc::ClientContext context;
  topos::v1::ListMapsRequest bad;
  bad.set_page_size(-1);
  topos::v1::ListMapsResponse response;
  EXPECT_EQ(stub_->ListMaps(&context, bad, &response).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  grpc::ClientContext context2;
  bad.set_page_size(1);
  bad.set_page_token("forged");
  EXPECT_EQ(stub_->ListMaps(&context2, bad, &response).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(ToposServerTest, CreateMapValidatesAndIsIdempotent) {
  topos::v1::CreateMapRequest request;
  request.set_map_id("robots-lab");
  request.set_request_id("7f0c3a");
  topos::v1::Map first, second, third;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->CreateMap(&context, request, &first).ok());
  }
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->CreateMap(&context, request, &second).ok()) << "retry with the same id";
  }
  EXPECT_EQ(first.SerializeAsString(), second.SerializeAsString());
  request.clear_request_id();
  {
    grpc::ClientContext context;
    EXPECT_EQ(stub_->CreateMap(&context, request, &third).error_code(),
              grpc::StatusCode::ALREADY_EXISTS);
  }
  for (const char* bad_id : {"", "Upper", "9starts-with-digit", "has/slash"}) {
    grpc::ClientContext context;
    request.set_map_id(bad_id);
    grpc::Status status = stub_->CreateMap(&context, request, &third);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad_id;
    EXPECT_NE(status.error_message().find("map_id"), std::string::npos);
  }
  grpc::ClientContext context;
  request.set_map_id("bad-config");
  request.mutable_map()->mutable_config()->mutable_detector()->set_min_place_frames(0);
  grpc::Status status = stub_->CreateMap(&context, request, &third);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("map.config.detector"), std::string::npos)
      << status.error_message();
}

TEST_F(ToposServerTest, NavigateLearnsPlaces) {
  const topos::v1::Map map = CreateMap("campus");
  const auto frames = SyntheticRun({0, 1, 2, 3}, 20, 6, map.descriptor_fingerprint());
  SessionResult result = RunSession(stub_.get(), OpenFor(map.name(), "robot-a"), frames);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  ASSERT_FALSE(result.events.empty());
  EXPECT_TRUE(result.events.front().has_session_opened());
  EXPECT_FALSE(result.events.front().session_opened().resume_token().empty());
  EXPECT_EQ(result.Count(NavigateEvent::kFrameResult), static_cast<int>(frames.size()));
  EXPECT_EQ(result.Count(NavigateEvent::kFrameError), 0);
  // Four runs of coherent frames separated by transitions: four places (the
  // last one closes when the stream half-closes).
  EXPECT_EQ(result.Count(NavigateEvent::kPlaceDetected), 4);
  // Four distinct scenes, each seen once: four learns, no recognition (a
  // recognition here would merge two different places).
  const int learned = result.Count(NavigateEvent::kPlaceLearned);
  EXPECT_EQ(learned, 4);
  EXPECT_EQ(result.Count(NavigateEvent::kPlaceRecognized), 0);
  uint64_t last_ack = 0;
  for (const auto& event : result.events) {
    if (!event.has_acknowledgement()) continue;
    EXPECT_GE(event.acknowledgement().sequence_number(), last_ack);
    last_ack = event.acknowledgement().sequence_number();
  }
  EXPECT_EQ(last_ack, frames.back().sequence_number());

  const auto places = ListAllPlaces(map.name());
  ASSERT_EQ(static_cast<int>(places.size()), learned);
  grpc::ClientContext context;
  topos::v1::GetPlaceRequest request;
  request.set_name(places[0].name());
  topos::v1::Place place;
  ASSERT_TRUE(stub_->GetPlace(&context, request, &place).ok());
  EXPECT_EQ(place.contributing_robots_size(), 1);
  EXPECT_EQ(place.contributing_robots(0), "robot-a");
  EXPECT_GE(place.member_count(), 15);
  EXPECT_EQ(place.members_size(), place.member_count());
  EXPECT_EQ(place.mean_size(), kGradientBlockLength);  // the place view
  topos::v1::Map updated;
  ASSERT_TRUE(GetMap(map.name(), &updated).ok());
  EXPECT_EQ(updated.place_count(), learned);
  EXPECT_EQ(updated.frame_count(), static_cast<int64_t>(frames.size()));

  // The metrics saw the same stream.
  double frames_counted = 0, learned_counted = -1;
  uint64_t latencies = 0;
  for (const auto& family : server_->metrics().registry()->Collect()) {
    if (family.name == "topos_frames_processed_total") {
      for (const auto& metric : family.metric) frames_counted += metric.counter.value;
    }
    // One frame->event latency per frame: the stream has finished, so every
    // FrameResult write has completed.
    if (family.name == "topos_frame_event_latency_seconds") {
      latencies = family.metric.at(0).histogram.sample_count;
    }
    if (family.name == "topos_places_learned_total") {
      learned_counted = family.metric.at(0).counter.value;
    }
  }
  EXPECT_EQ(frames_counted, static_cast<double>(frames.size()));
  EXPECT_EQ(latencies, frames.size());
  EXPECT_EQ(learned_counted, learned);
}

TEST_F(ToposServerTest, BadFramesAreFrameErrorsAndTheStreamGoesOn) {
  const topos::v1::Map map = CreateMap("bad-frames");
  const uint64_t fp = map.descriptor_fingerprint();
  std::vector<topos::v1::Frame> frames;
  auto add = [&](auto fill) {
    topos::v1::Frame frame;
    frame.set_sequence_number(frames.size() + 1);
    fill(&frame);
    frames.push_back(frame);
  };
  cv::Mat image(48, 64, CV_8UC3, cv::Scalar(10, 100, 200));
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", image, jpeg);
  add([](topos::v1::Frame* f) {  // 1: garbage bytes
    f->mutable_encoded_image()->set_data("definitely not an image");
    f->mutable_encoded_image()->set_width(64);
    f->mutable_encoded_image()->set_height(48);
  });
  add([&](topos::v1::Frame* f) {  // 2: truncated JPEG
    f->mutable_encoded_image()->set_data(std::string(jpeg.begin(), jpeg.begin() + jpeg.size() / 2));
    f->mutable_encoded_image()->set_width(64);
    f->mutable_encoded_image()->set_height(48);
  });
  add([](topos::v1::Frame* f) {  // 3: a PNG header claiming 100000 x 100000
    std::string png("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\x01\x86\xa0\0\x01\x86\xa0\x08\x02\0\0\0",
                    29);
    png += std::string(4, '\0') + std::string("\0\0\0\0IEND\xae\x42\x60\x82", 12);
    f->mutable_encoded_image()->set_data(png);
    f->mutable_encoded_image()->set_width(100000);
    f->mutable_encoded_image()->set_height(100000);
  });
  add([&](topos::v1::Frame* f) {  // 4: descriptor of the wrong length
    *f->mutable_precomputed_descriptor() = SyntheticDescriptor(0, 1, fp);
    f->mutable_precomputed_descriptor()->mutable_values()->RemoveLast();
  });
  add([&](topos::v1::Frame* f) {  // 5: descriptor of another configuration
    *f->mutable_precomputed_descriptor() = SyntheticDescriptor(0, 1, fp ^ 1);
  });
  add([](topos::v1::Frame*) {});  // 6: no content
  add([&](topos::v1::Frame* f) {  // 7: a good frame
    *f->mutable_precomputed_descriptor() = SyntheticDescriptor(0, 1, fp);
  });
  add([&](topos::v1::Frame* f) {  // 8: a good JPEG
    f->mutable_encoded_image()->set_data(std::string(jpeg.begin(), jpeg.end()));
    f->mutable_encoded_image()->set_width(64);
    f->mutable_encoded_image()->set_height(48);
  });

  SessionResult result = RunSession(stub_.get(), OpenFor(map.name(), "robot-b"), frames);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  std::map<uint64_t, topos::v1::FrameError> errors;
  std::set<uint64_t> results;
  for (const auto& event : result.events) {
    if (event.has_frame_error())
      errors[event.frame_error().sequence_number()] = event.frame_error();
    if (event.has_frame_result()) results.insert(event.frame_result().sequence_number());
  }
  const int kInvalid = static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_EQ(errors.size(), 6u);
  EXPECT_EQ(errors[1].code(), kInvalid);
  EXPECT_EQ(errors[1].field(), "frame.encoded_image.data");
  EXPECT_EQ(errors[2].code(), kInvalid);
  EXPECT_NE(errors[2].message().find("truncated"), std::string::npos) << errors[2].message();
  EXPECT_EQ(errors[3].code(), static_cast<int>(grpc::StatusCode::RESOURCE_EXHAUSTED));
  EXPECT_EQ(errors[4].field(), "frame.precomputed_descriptor.values");
  EXPECT_EQ(errors[5].field(), "frame.precomputed_descriptor.config_fingerprint");
  EXPECT_EQ(errors[6].field(), "frame.content");
  EXPECT_EQ(results, (std::set<uint64_t>{7, 8})) << "good frames after bad ones still processed";
}

TEST_F(ToposServerTest, SessionLevelErrorsEndTheStreamAndTheServerStillServes) {
  const topos::v1::Map map = CreateMap("still-serving");
  SessionResult unknown = RunSession(stub_.get(), OpenFor("maps/nowhere", "r"), {});
  EXPECT_EQ(unknown.status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_TRUE(GetMap(map.name()).ok());

  SessionResult bad_robot = RunSession(stub_.get(), OpenFor(map.name(), "no spaces!"), {});
  EXPECT_EQ(bad_robot.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  std::vector<topos::v1::NavigateRequest> frame_first(1);
  frame_first[0].mutable_frame()->set_sequence_number(1);
  SessionResult no_open = RunRequests(stub_.get(), frame_first);
  EXPECT_EQ(no_open.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_TRUE(GetMap(map.name()).ok());

  topos::v1::Frame huge;
  huge.set_sequence_number(1);
  huge.mutable_encoded_image()->set_data(std::string(2 << 20, 'x'));  // > 1 MiB limit
  SessionResult oversized = RunSession(stub_.get(), OpenFor(map.name(), "r"), {huge});
  EXPECT_EQ(oversized.status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
      << oversized.status.error_message();
  EXPECT_TRUE(GetMap(map.name()).ok());
}

TEST_F(ToposServerTest, ResumedSessionSkipsProcessedFramesAndContinuesThePlace) {
  const topos::v1::Map map = CreateMap("resume");
  const auto frames = SyntheticRun({0, 1}, 20, 6, map.descriptor_fingerprint());
  const size_t cut = 30;  // inside the second place
  std::string token;
  {
    grpc::ClientContext context;
    auto stream = stub_->Navigate(&context);
    topos::v1::NavigateRequest open;
    *open.mutable_open() = OpenFor(map.name(), "robot-r");
    ASSERT_TRUE(stream->Write(open));
    for (size_t i = 0; i < cut; ++i) {
      topos::v1::NavigateRequest request;
      *request.mutable_frame() = frames[i];
      ASSERT_TRUE(stream->Write(request));
    }
    // Read until the last frame's result, then drop the connection.
    NavigateEvent event;
    while (stream->Read(&event)) {
      if (event.has_session_opened()) token = event.session_opened().resume_token();
      if (event.has_frame_result() && event.frame_result().sequence_number() == cut) break;
    }
    context.TryCancel();
    stream->Finish().IgnoreError();
  }
  ASSERT_FALSE(token.empty());

  topos::v1::OpenSession resume = OpenFor(map.name(), "robot-r");
  resume.set_resume_token(token);
  // Resend from a little before the cut, as a robot unsure of the last ack.
  std::vector<topos::v1::Frame> rest(frames.begin() + cut - 5, frames.end());
  // ABORTED means the dropped stream is still storing the session (a synced
  // write; on a loaded 2-core machine that took over a second, which made a
  // 1 s retry budget flaky). Retry for up to 30 s of wall time: the checks
  // below are unchanged, only the wait for the old stream is longer.
  SessionResult result =
      RunSessionRetryingAborted(stub_.get(), resume, rest, std::chrono::seconds(30));
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  ASSERT_TRUE(result.events.front().has_session_opened());
  EXPECT_TRUE(result.events.front().session_opened().resumed());
  EXPECT_EQ(result.events.front().session_opened().last_processed_sequence_number(), cut);
  int duplicates = 0;
  for (const auto& event : result.events) {
    duplicates += event.has_frame_result() &&
                  event.frame_result().status() == topos::v1::FRAME_STATUS_DUPLICATE;
  }
  EXPECT_EQ(duplicates, 5);
  // The place open at the cut was cut in two streams but is detected as an
  // uninterrupted stream of the same frames detects it (whatever the
  // segmentation makes of the synthetic run): same places, same frames.
  const topos::v1::Map whole_map = CreateMap("resume-whole");
  std::vector<topos::v1::Frame> whole_frames =
      SyntheticRun({0, 1}, 20, 6, whole_map.descriptor_fingerprint());
  SessionResult whole =
      RunSession(stub_.get(), OpenFor(whole_map.name(), "robot-w"), whole_frames);
  ASSERT_TRUE(whole.status.ok()) << whole.status.error_message();
  auto places_after_cut = [cut](const SessionResult& run) {
    std::vector<std::pair<uint64_t, uint64_t>> ranges;
    for (const auto& event : run.events) {
      if (event.has_place_detected() && event.place_detected().last_sequence_number() > cut) {
        ranges.emplace_back(event.place_detected().first_sequence_number(),
                            event.place_detected().last_sequence_number());
      }
    }
    return ranges;
  };
  ASSERT_FALSE(places_after_cut(whole).empty());
  EXPECT_EQ(places_after_cut(result), places_after_cut(whole));
  EXPECT_LE(places_after_cut(result).front().first, cut) << "the open place was continued";
  topos::v1::Map updated;
  ASSERT_TRUE(GetMap(map.name(), &updated).ok());
  EXPECT_EQ(updated.frame_count(), static_cast<int64_t>(frames.size())) << "no frame counted twice";

  topos::v1::OpenSession forged = resume;
  forged.set_resume_token(token.substr(0, token.find('.')) + ".0000");
  EXPECT_EQ(RunSession(stub_.get(), forged, {}).status.error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(ToposServerTest, RestartRestoresTheMapAndItsDecisions) {
  const topos::v1::Map map = CreateMap("durable");
  const uint64_t fp = map.descriptor_fingerprint();
  SessionResult run = RunSession(stub_.get(), OpenFor(map.name(), "robot-a"),
                                 SyntheticRun({0, 1, 2, 3}, 20, 6, fp));
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  // Queries: a revisit of place 2 and an unseen place.
  const auto revisit = SyntheticRun({2}, 12, 0, fp, 5000);
  const auto unseen = SyntheticRun({9}, 12, 0, fp, 6000);
  const auto before_revisit = Recognize(map.name(), revisit);
  const auto before_unseen = Recognize(map.name(), unseen);
  const auto places_before = ListAllPlaces(map.name());
  ASSERT_FALSE(places_before.empty());

  Restart();

  using google::protobuf::util::MessageDifferencer;
  EXPECT_TRUE(MessageDifferencer::Equals(Recognize(map.name(), revisit), before_revisit))
      << before_revisit.DebugString();
  EXPECT_TRUE(MessageDifferencer::Equals(Recognize(map.name(), unseen), before_unseen));
  const auto places_after = ListAllPlaces(map.name());
  ASSERT_EQ(places_after.size(), places_before.size());
  for (size_t i = 0; i < places_after.size(); ++i) {
    EXPECT_TRUE(MessageDifferencer::Equals(places_after[i], places_before[i])) << i;
  }
  // And it keeps learning after the restart.
  SessionResult more =
      RunSession(stub_.get(), OpenFor(map.name(), "robot-b"), SyntheticRun({5, 6}, 20, 6, fp));
  ASSERT_TRUE(more.status.ok()) << more.status.error_message();
  EXPECT_EQ(more.Count(NavigateEvent::kPlaceDetected), 2);
}

TEST_F(ToposServerTest, ExportImportRoundTripAndChecksum) {
  const topos::v1::Map map = CreateMap("origin");
  ASSERT_TRUE(RunSession(stub_.get(), OpenFor(map.name(), "robot-a"),
                         SyntheticRun({0, 1, 2}, 20, 6, map.descriptor_fingerprint()))
                  .status.ok());
  std::vector<topos::v1::MapArchiveChunk> chunks;
  {
    grpc::ClientContext context;
    topos::v1::ExportMapRequest request;
    request.set_name(map.name());
    auto reader = stub_->ExportMap(&context, request);
    topos::v1::MapArchiveChunk chunk;
    while (reader->Read(&chunk)) chunks.push_back(chunk);
    ASSERT_TRUE(reader->Finish().ok());
  }
  ASSERT_GE(chunks.size(), 3u);
  EXPECT_TRUE(chunks.front().has_header());
  EXPECT_TRUE(chunks.back().has_trailer());

  auto import = [&](const std::string& id, std::vector<topos::v1::MapArchiveChunk> parts,
                    topos::v1::Map* out) {
    grpc::ClientContext context;
    auto writer = stub_->ImportMap(&context, out);
    topos::v1::ImportMapRequest target;
    target.mutable_target()->set_map_id(id);
    writer->Write(target);
    for (const auto& part : parts) {
      topos::v1::ImportMapRequest request;
      *request.mutable_chunk() = part;
      if (!writer->Write(request)) break;
    }
    writer->WritesDone();
    return writer->Finish();
  };
  topos::v1::Map copy;
  grpc::Status imported = import("copy", chunks, &copy);
  ASSERT_TRUE(imported.ok()) << imported.error_message();
  EXPECT_EQ(copy.name(), "maps/copy");
  const auto original_places = ListAllPlaces(map.name());
  const auto copied_places = ListAllPlaces("maps/copy");
  ASSERT_EQ(copied_places.size(), original_places.size());
  EXPECT_EQ(copy.place_count(), static_cast<int64_t>(original_places.size()));

  auto corrupt = chunks;
  corrupt.back().mutable_trailer()->set_crc32c(chunks.back().trailer().crc32c() ^ 1);
  topos::v1::Map ignored;
  EXPECT_EQ(import("corrupt", corrupt, &ignored).error_code(), grpc::StatusCode::DATA_LOSS);
  EXPECT_EQ(GetMap("maps/corrupt").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(import("copy", chunks, &ignored).error_code(), grpc::StatusCode::ALREADY_EXISTS);
}

TEST_F(ToposServerTest, WatchMapSeesAnotherRobotsPlaces) {
  const topos::v1::Map map = CreateMap("watched");
  const auto frames = SyntheticRun({0, 1}, 20, 6, map.descriptor_fingerprint());
  constexpr int kPlaces = 2;  // SyntheticRun's two scenes, each learned once
  grpc::ClientContext watch_context;
  // Only a guard against a hang: the reader stops at the last place.
  watch_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  topos::v1::WatchMapRequest watch;
  watch.set_map(map.name());
  auto watcher = stub_->WatchMap(&watch_context, watch);
  // The initial metadata says the watch is registered: every place the
  // other robot learns from now on reaches it.
  watcher->WaitForInitialMetadata();
  // Written by the reader only; read here after the join.
  std::vector<NavigateEvent> seen;
  std::thread reader([&] {
    int learned = 0;
    NavigateEvent event;
    while (learned < kPlaces && watcher->Read(&event)) {
      seen.push_back(event);
      learned += event.has_place_learned();
    }
  });
  const SessionResult run = RunSession(stub_.get(), OpenFor(map.name(), "robot-w"), frames);
  reader.join();
  watch_context.TryCancel();
  watcher->Finish().IgnoreError();
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();

  std::vector<std::string> robot_learned;
  for (const auto& event : run.events) {
    if (event.has_place_learned()) robot_learned.push_back(event.place_learned().place());
  }
  ASSERT_EQ(robot_learned.size(), static_cast<size_t>(kPlaces));
  std::vector<std::string> watcher_learned;
  for (const auto& event : seen) {
    EXPECT_EQ(event.robot_id(), "robot-w");
    EXPECT_EQ(event.map(), map.name());
    if (event.has_place_learned()) watcher_learned.push_back(event.place_learned().place());
  }
  // The same places, in the order the robot learned them.
  EXPECT_EQ(watcher_learned, robot_learned);
}

TEST_F(ToposServerTest, DeleteMapRefusedWhileARobotNavigates) {
  const topos::v1::Map map = CreateMap("busy");
  auto delete_map = [&] {
    grpc::ClientContext context;
    topos::v1::DeleteMapRequest request;
    request.set_name(map.name());
    topos::v1::DeleteMapResponse response;
    return stub_->DeleteMap(&context, request, &response);
  };
  {
    grpc::ClientContext context;
    auto stream = stub_->Navigate(&context);
    topos::v1::NavigateRequest open;
    *open.mutable_open() = OpenFor(map.name(), "robot-d");
    ASSERT_TRUE(stream->Write(open));
    NavigateEvent event;
    ASSERT_TRUE(stream->Read(&event));
    ASSERT_TRUE(event.has_session_opened());
    EXPECT_EQ(delete_map().error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    stream->WritesDone();
    while (stream->Read(&event)) {
    }
    ASSERT_TRUE(stream->Finish().ok());
  }
  EXPECT_TRUE(delete_map().ok());
  EXPECT_EQ(GetMap(map.name()).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ToposServerTest, TwoRobotsAtTheSamePlaceLearnItOnce) {
  grpc::ClientContext context;
  topos::v1::CreateMapRequest request;
  request.set_map_id("shared");
  // A permissive threshold so that synthetic revisits are recognised.
  request.mutable_map()->mutable_config()->mutable_memory()->set_recognition_threshold(0.3);
  topos::v1::Map map;
  ASSERT_TRUE(stub_->CreateMap(&context, request, &map).ok());
  const uint64_t fp = map.descriptor_fingerprint();
  ASSERT_TRUE(
      RunSession(stub_.get(), OpenFor(map.name(), "robot-a"), SyntheticRun({0, 1, 2}, 20, 6, fp))
          .status.ok());
  // Both robots now walk through place 7 at the same time.
  SessionResult a, b;
  std::thread ta([&] {
    a = RunSession(stub_.get(), OpenFor(map.name(), "robot-a"), SyntheticRun({7}, 20, 0, fp, 100));
  });
  std::thread tb([&] {
    b = RunSession(stub_.get(), OpenFor(map.name(), "robot-b"), SyntheticRun({7}, 20, 0, fp, 100));
  });
  ta.join();
  tb.join();
  ASSERT_TRUE(a.status.ok()) << a.status.error_message();
  ASSERT_TRUE(b.status.ok()) << b.status.error_message();
  EXPECT_EQ(a.Count(NavigateEvent::kPlaceDetected) + b.Count(NavigateEvent::kPlaceDetected), 2);
  EXPECT_EQ(a.Count(NavigateEvent::kPlaceLearned) + b.Count(NavigateEvent::kPlaceLearned), 1);
  EXPECT_EQ(a.Count(NavigateEvent::kPlaceRecognized) + b.Count(NavigateEvent::kPlaceRecognized), 1);
  const auto places = ListAllPlaces(map.name());
  ASSERT_EQ(places.size(), 4u);
  EXPECT_EQ(places.back().contributing_robots_size(), 2) << places.back().ShortDebugString();
}

TEST_F(ToposServerTest, ShutdownDrainsOpenStreamsAndStoresTheirSessions) {
  const topos::v1::Map map = CreateMap("drain");
  const auto frames = SyntheticRun({0}, 12, 0, map.descriptor_fingerprint());
  std::string token;
  grpc::ClientContext context;
  auto stream = stub_->Navigate(&context);
  topos::v1::NavigateRequest open;
  *open.mutable_open() = OpenFor(map.name(), "robot-s");
  ASSERT_TRUE(stream->Write(open));
  for (const auto& frame : frames) {
    topos::v1::NavigateRequest request;
    *request.mutable_frame() = frame;
    ASSERT_TRUE(stream->Write(request));
  }
  NavigateEvent event;
  while (stream->Read(&event)) {
    if (event.has_session_opened()) token = event.session_opened().resume_token();
    if (event.has_frame_result() && event.frame_result().sequence_number() == frames.size()) break;
  }
  // The robot keeps its stream open; the server is told to stop.
  std::thread stopper([&] { server_->Shutdown(); });
  while (stream->Read(&event)) {
  }
  const grpc::Status ended = stream->Finish();
  stopper.join();
  EXPECT_FALSE(ended.ok());
  server_.reset();
  Start();
  topos::v1::OpenSession resume = OpenFor(map.name(), "robot-s");
  resume.set_resume_token(token);
  SessionResult resumed = RunSession(stub_.get(), resume, {});
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  EXPECT_EQ(resumed.events.front().session_opened().last_processed_sequence_number(),
            frames.size());
}

TEST_F(ToposServerTest, GardensPointFramesEndToEnd) {
  TOPOS_REQUIRE_GARDENS_POINT(gp);
  const topos::v1::Map map = CreateMap("gardens-point");
  const auto files = ListImages(gp / "day_right");
  ASSERT_GE(files.size(), 40u);
  std::vector<topos::v1::Frame> frames;
  for (size_t i = 0; i < 40; ++i) {
    std::ifstream in(files[i], std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    topos::v1::Frame frame;
    frame.set_sequence_number(i + 1);
    frame.mutable_encoded_image()->set_data(bytes);
    frame.mutable_encoded_image()->set_width(960);
    frame.mutable_encoded_image()->set_height(540);
    frames.push_back(std::move(frame));
  }
  SessionResult result = RunSession(stub_.get(), OpenFor(map.name(), "walker"), frames);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  EXPECT_EQ(result.Count(NavigateEvent::kFrameError), 0);
  EXPECT_EQ(result.Count(NavigateEvent::kFrameResult), 40);
  int informative = 0;
  for (const auto& event : result.events) {
    informative += event.has_frame_result() &&
                   event.frame_result().status() != topos::v1::FRAME_STATUS_UNINFORMATIVE;
  }
  EXPECT_GT(informative, 30) << "daylight frames are informative";
}

}  // namespace
}  // namespace topos::testing
