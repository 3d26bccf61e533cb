// Place thumbnails: the bounded JPEG made from one frame (core/place_thumbnail.h),
// the sample of candidate frames a session keeps (thumbnail_candidates.h),
// and, over real loopback gRPC and a real RocksDB, the thumbnail a place
// learned from JPEG frames carries in GetPlace/ListPlaces' full view only —
// across a restart and an export/import, and for a place open across a
// cancel and resume (parked_thumbnails.h) — and that a place learned from
// descriptors has none.
#include "core/place_thumbnail.h"

#include <chrono>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bench/lib/synthetic_site.h"
#include "client/navigation_client.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "server/parked_thumbnails.h"
#include "server/thumbnail_candidates.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using server::ParkedThumbnails;
using server::ThumbnailCandidates;

std::string Encode(const cv::Mat& image, const std::string& ext) {
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(ext, image, bytes));
  return std::string(bytes.begin(), bytes.end());
}

cv::Mat Decode(const std::string& bytes) {
  return cv::imdecode(
      cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
      cv::IMREAD_UNCHANGED);
}

// Uniform noise: the worst case for a JPEG's size.
cv::Mat Noise(int width, int height) {
  cv::Mat image(height, width, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  return image;
}

TEST(MakeThumbnailJpegTest, FitsTheBoundsAndKeepsTheAspect) {
  struct Case {
    cv::Mat image;
    std::string ext;
    int width, height;
  };
  const std::vector<Case> cases = {
      {Noise(640, 480), ".jpg", 96, 72},    // DCT-reduced decode, then resized
      {Noise(1920, 1080), ".jpg", 96, 54},  // 1/8 decode
      {Noise(480, 640), ".png", 72, 96},    // portrait PNG
      {Noise(64, 48), ".jpg", 64, 48},      // never enlarged
  };
  for (const Case& c : cases) {
    absl::StatusOr<std::string> jpeg = MakeThumbnailJpeg(Encode(c.image, c.ext));
    ASSERT_TRUE(jpeg.ok()) << jpeg.status();
    EXPECT_LE(jpeg->size(), static_cast<size_t>(kThumbnailMaxBytes));
    const cv::Mat thumbnail = Decode(*jpeg);
    ASSERT_FALSE(thumbnail.empty());
    EXPECT_EQ(thumbnail.cols, c.width) << c.image.cols << "x" << c.image.rows << c.ext;
    EXPECT_EQ(thumbnail.rows, c.height);
    EXPECT_LE(std::max(thumbnail.cols, thumbnail.rows), kThumbnailMaxSide);
  }
}

TEST(MakeThumbnailJpegTest, KeepsWhatTheFrameShows) {
  // Left half dark, right half bright: still so in the thumbnail.
  cv::Mat image(480, 640, CV_8UC3, cv::Scalar::all(20));
  image(cv::Rect(320, 0, 320, 480)).setTo(cv::Scalar::all(230));
  absl::StatusOr<std::string> jpeg = MakeThumbnailJpeg(Encode(image, ".jpg"));
  ASSERT_TRUE(jpeg.ok()) << jpeg.status();
  const cv::Mat thumbnail = Decode(*jpeg);
  ASSERT_EQ(thumbnail.cols, 96);
  EXPECT_LT(cv::mean(thumbnail(cv::Rect(0, 0, 40, 72)))[0], 40);
  EXPECT_GT(cv::mean(thumbnail(cv::Rect(56, 0, 40, 72)))[0], 210);
}

TEST(MakeThumbnailJpegTest, GarbageIsAnError) {
  EXPECT_FALSE(MakeThumbnailJpeg("not an image").ok());
  std::string truncated = Encode(Noise(64, 48), ".jpg");
  truncated.resize(40);
  EXPECT_FALSE(MakeThumbnailJpeg(truncated).ok());
}

// A place of frames first..last whose descriptor is {i} for frame i and
// whose mean is {mean}.
DetectedPlace Place(uint64_t first, uint64_t last, float mean) {
  DetectedPlace place;
  for (uint64_t i = first; i <= last; ++i) {
    place.frame_ids.push_back(i);
    place.descriptors.push_back({static_cast<float>(i)});
  }
  place.mean = {mean};
  return place;
}

TEST(ThumbnailCandidatesTest, KeepsABoundedEvenSampleAndChoosesTheTypicalMember) {
  ThumbnailCandidates candidates;
  for (uint64_t i = 1; i <= 100; ++i) {
    candidates.Offer(i, "frame " + std::to_string(i));
    EXPECT_LE(candidates.size(), ThumbnailCandidates::kMaxCandidates);
  }
  EXPECT_GE(candidates.size(), ThumbnailCandidates::kMaxCandidates / 2);
  // Frames 1..100 kept at a stride of 16: 1, 17, 33, 49, 65, 81, 97. The
  // member nearest a mean of 50 is frame 49.
  const ThumbnailCandidates::Candidate* chosen = candidates.Choose(Place(1, 100, 50.0f));
  ASSERT_NE(chosen, nullptr);
  EXPECT_EQ(chosen->sequence_number, 49u);
  EXPECT_EQ(chosen->encoded, "frame 49");
  // Every kept frame keeps its bytes through the compactions (the first,
  // which never moves, included).
  chosen = candidates.Choose(Place(1, 100, 1.0f));
  ASSERT_NE(chosen, nullptr);
  EXPECT_EQ(chosen->sequence_number, 1u);
  EXPECT_EQ(chosen->encoded, "frame 1");
  for (uint64_t i : {17, 33, 65, 81, 97}) {
    chosen = candidates.Choose(Place(i, i, static_cast<float>(i)));
    ASSERT_NE(chosen, nullptr) << i;
    EXPECT_EQ(chosen->encoded, "frame " + std::to_string(i));
  }
  // Only members count: of frames 60..70 the sample holds 65.
  chosen = candidates.Choose(Place(60, 70, 50.0f));
  ASSERT_NE(chosen, nullptr);
  EXPECT_EQ(chosen->sequence_number, 65u);
  EXPECT_EQ(candidates.Choose(Place(2, 16, 8.0f)), nullptr);

  // After the place, the sample starts again from the frames after it.
  candidates.DropThrough(90);
  EXPECT_EQ(candidates.size(), 1);  // 97
  for (uint64_t i = 101; i <= 103; ++i) candidates.Offer(i, "frame " + std::to_string(i));
  chosen = candidates.Choose(Place(95, 103, 102.0f));
  ASSERT_NE(chosen, nullptr);
  EXPECT_EQ(chosen->sequence_number, 102u);
}

TEST(ThumbnailCandidatesTest, DropAfterForgetsTheFramesAboveTheStoredPosition) {
  ThumbnailCandidates candidates;
  for (uint64_t i = 1; i <= 6; ++i) candidates.Offer(i, "frame " + std::to_string(i));
  EXPECT_EQ(candidates.bytes(), 6 * 7);
  candidates.DropAfter(4);
  EXPECT_EQ(candidates.size(), 4);
  // The client resends 5 and 6: offered again, in order.
  for (uint64_t i = 5; i <= 6; ++i) candidates.Offer(i, "frame " + std::to_string(i));
  const ThumbnailCandidates::Candidate* chosen = candidates.Choose(Place(1, 6, 6.0f));
  ASSERT_NE(chosen, nullptr);
  EXPECT_EQ(chosen->sequence_number, 6u);
}

TEST(ParkedThumbnailsTest, ATakeGetsWhatTheSessionParkedOnce) {
  ParkedThumbnails parked(/*max_bytes=*/100);
  ThumbnailCandidates a;
  a.Offer(1, std::string(30, 'a'));
  parked.Park("s1", std::move(a));
  parked.Park("s2", ThumbnailCandidates());  // nothing to keep
  EXPECT_EQ(parked.sessions(), 1);
  EXPECT_FALSE(parked.Take("s2").has_value());
  std::optional<ThumbnailCandidates> taken = parked.Take("s1");
  ASSERT_TRUE(taken.has_value());
  EXPECT_EQ(taken->size(), 1);
  EXPECT_FALSE(parked.Take("s1").has_value());
  EXPECT_EQ(parked.bytes(), 0);
}

TEST(ParkedThumbnailsTest, TheBoundDropsTheOldestSessionFirst) {
  ParkedThumbnails parked(/*max_bytes=*/100);
  for (const char* session : {"s1", "s2", "s3"}) {
    ThumbnailCandidates c;
    c.Offer(1, std::string(40, 'x'));
    parked.Park(session, std::move(c));
  }
  EXPECT_EQ(parked.sessions(), 2);
  EXPECT_EQ(parked.bytes(), 80);
  EXPECT_FALSE(parked.Take("s1").has_value());
  EXPECT_TRUE(parked.Take("s3").has_value());
  ThumbnailCandidates too_big;
  too_big.Offer(1, std::string(101, 'x'));
  parked.Park("s4", std::move(too_big));
  EXPECT_FALSE(parked.Take("s4").has_value());
  EXPECT_TRUE(parked.Take("s2").has_value());
}

// A server in a scratch directory that can be restarted on the same data.
class PlaceThumbnailServerTest : public ::testing::Test {
 protected:
  void SetUp() override { Start(); }

  void Start() {
    server_.reset();
    auto server = server::ToposServer::Start(LoopbackOptions((dir_.path() / "db").string()));
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    stub_ = Connect(server_->port());
    auto client = client::NavigationClient::Create("127.0.0.1:" + std::to_string(server_->port()));
    ASSERT_TRUE(client.ok()) << client.status();
    client_ = std::move(*client);
  }

  // The synthetic site's cloudy walk as JPEG frames (48 frames at 320x240:
  // several places under the default settings, as tests/client's pages).
  static std::vector<topos::v1::Frame> SiteFrames() {
    bench::SiteOptions options;
    options.condition = *bench::ParseLightingCondition("cloudy");
    options.frames = 48;
    options.width = 320;
    options.height = 240;
    auto site = bench::SyntheticSite::Create(options);
    EXPECT_TRUE(site.ok()) << site.status();
    std::vector<topos::v1::Frame> frames;
    for (int i = 0; site.ok() && i < site->frame_count(); ++i) {
      absl::StatusOr<cv::Mat> image = site->Render(i);
      EXPECT_TRUE(image.ok()) << image.status();
      if (!image.ok()) break;
      topos::v1::Frame frame;
      frame.set_sequence_number(i + 1);
      frame.mutable_encoded_image()->set_data(Encode(*image, ".jpg"));  // size from the header
      frames.push_back(std::move(frame));
    }
    return frames;
  }

  std::vector<topos::v1::Place> List(const std::string& map, topos::v1::PlaceView view) {
    auto places = client_->ListPlaces(map, view);
    EXPECT_TRUE(places.ok()) << places.status();
    return places.ok() ? *places : std::vector<topos::v1::Place>();
  }

  // Every place has a JPEG within the bounds; returns their bytes.
  std::vector<std::string> ExpectThumbnails(const std::string& map) {
    std::vector<std::string> out;
    for (const topos::v1::Place& place : List(map, topos::v1::PLACE_VIEW_FULL)) {
      const std::string& jpeg = place.thumbnail_jpeg();
      EXPECT_FALSE(jpeg.empty()) << place.name();
      if (jpeg.empty()) continue;
      EXPECT_LE(jpeg.size(), static_cast<size_t>(kThumbnailMaxBytes)) << place.name();
      const cv::Mat image = Decode(jpeg);
      EXPECT_FALSE(image.empty()) << place.name();
      EXPECT_EQ(image.cols, kThumbnailMaxSide) << place.name();  // 320x240 -> 96x72
      EXPECT_EQ(image.rows, 72) << place.name();
      out.push_back(jpeg);
    }
    return out;
  }

  ScratchDir dir_;
  std::unique_ptr<server::ToposServer> server_;
  std::unique_ptr<topos::v1::Topos::Stub> stub_;
  std::unique_ptr<client::NavigationClient> client_;
};

TEST_F(PlaceThumbnailServerTest, FullViewHasOneBoundedJpegPerPlaceThatSurvivesRestartAndImport) {
  CreateTestMap(stub_.get(), "site");
  SessionResult walk = RunSession(stub_.get(), OpenFor("maps/site", "robot"), SiteFrames());
  ASSERT_TRUE(walk.status.ok()) << walk.status.error_message();
  const int learned = walk.Count(topos::v1::NavigateEvent::kPlaceLearned);
  ASSERT_GE(learned, 2);

  const std::vector<std::string> thumbnails = ExpectThumbnails("site");
  ASSERT_EQ(static_cast<int>(thumbnails.size()), learned);
  EXPECT_NE(thumbnails.front(), thumbnails.back());  // each its own place's frame
  // GetPlace: full by default, none in the basic view (nor in ListPlaces').
  auto full = client_->GetPlace("site", "1", topos::v1::PLACE_VIEW_FULL);
  ASSERT_TRUE(full.ok()) << full.status();
  EXPECT_EQ(full->thumbnail_jpeg(), thumbnails.front());
  auto basic = client_->GetPlace("site", "1", topos::v1::PLACE_VIEW_BASIC);
  ASSERT_TRUE(basic.ok()) << basic.status();
  EXPECT_TRUE(basic->thumbnail_jpeg().empty());
  for (const topos::v1::Place& place : List("site", topos::v1::PLACE_VIEW_BASIC)) {
    EXPECT_TRUE(place.thumbnail_jpeg().empty()) << place.name();
  }

  // Stored with the place: a restarted server returns the same bytes.
  Start();
  EXPECT_EQ(ExpectThumbnails("site"), thumbnails);

  // Carried by ExportMap / ImportMap.
  std::vector<topos::v1::MapArchiveChunk> chunks;
  ASSERT_TRUE(client_
                  ->ExportMap("site",
                              [&](const topos::v1::MapArchiveChunk& chunk) {
                                chunks.push_back(chunk);
                                return absl::OkStatus();
                              })
                  .ok());
  size_t next = 0;
  auto imported = client_->ImportMap("copy", [&]() -> absl::StatusOr<topos::v1::MapArchiveChunk> {
    if (next == chunks.size()) return absl::OutOfRangeError("end");
    return chunks[next++];
  });
  ASSERT_TRUE(imported.ok()) << imported.status();
  EXPECT_EQ(ExpectThumbnails("copy"), thumbnails);
}

// A place open when the robot's stream is cancelled gets the thumbnail it
// would have had without the cancel: the cut is the place's last frame, so
// after the resume none of its frames is sent again, and only the parked
// candidates can show it.
TEST_F(PlaceThumbnailServerTest, APlaceOpenAcrossACancelAndResumeKeepsItsThumbnail) {
  const std::vector<topos::v1::Frame> frames = SiteFrames();
  CreateTestMap(stub_.get(), "whole");
  SessionResult whole = RunSession(stub_.get(), OpenFor("maps/whole", "robot"), frames);
  ASSERT_TRUE(whole.status.ok()) << whole.status.error_message();
  const std::vector<std::string> expected = ExpectThumbnails("whole");
  ASSERT_GE(expected.size(), 2u);
  uint64_t cut = 0;  // the first place's last frame
  for (const topos::v1::NavigateEvent& e : whole.events) {
    if (e.has_place_detected()) {
      cut = e.place_detected().last_sequence_number();
      break;
    }
  }
  ASSERT_GT(cut, 0u);
  ASSERT_LT(cut, frames.size());

  CreateTestMap(stub_.get(), "split");
  std::string token;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    auto stream = stub_->Navigate(&context);
    topos::v1::NavigateRequest open;
    *open.mutable_open() = OpenFor("maps/split", "robot");
    bool written = stream->Write(open);
    for (uint64_t i = 0; written && i < cut; ++i) {
      topos::v1::NavigateRequest request;
      *request.mutable_frame() = frames[i];
      written = stream->Write(request);
    }
    // Every frame up to the cut processed, and the place still open.
    bool closed_early = false;
    topos::v1::NavigateEvent event;
    while (written && stream->Read(&event)) {
      closed_early = event.has_place_detected();
      if (closed_early) break;
      if (event.has_session_opened()) token = event.session_opened().resume_token();
      if (event.has_frame_result() && event.frame_result().sequence_number() == cut) break;
    }
    context.TryCancel();
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
    ASSERT_TRUE(written);
    ASSERT_FALSE(closed_early) << "the place closed before the cut";
  }
  ASSERT_FALSE(token.empty());
  topos::v1::OpenSession resume = OpenFor("maps/split", "robot");
  resume.set_resume_token(token);
  const std::vector<topos::v1::Frame> rest(frames.begin() + static_cast<std::ptrdiff_t>(cut),
                                           frames.end());
  SessionResult resumed =
      RunSessionRetryingAborted(stub_.get(), resume, rest, std::chrono::seconds(30));
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  ASSERT_FALSE(resumed.events.empty());
  ASSERT_TRUE(resumed.events[0].has_session_opened());
  EXPECT_EQ(resumed.events[0].session_opened().last_processed_sequence_number(), cut);
  // The same places, each with the same thumbnail as without the cancel.
  EXPECT_EQ(ExpectThumbnails("split"), expected);
}

TEST_F(PlaceThumbnailServerTest, PlacesLearnedFromDescriptorsHaveNone) {
  // The coherency detector cuts SyntheticRun's descriptors into its places.
  topos::v1::MapConfig config;
  config.mutable_detector()->set_segmentation(topos::v1::SEGMENTATION_COHERENCY);
  const topos::v1::Map map = CreateTestMap(stub_.get(), "descriptors", config);
  SessionResult walk = RunSession(stub_.get(), OpenFor(map.name(), "robot"),
                                  SyntheticRun({0, 1, 2}, 20, 6, map.descriptor_fingerprint()));
  ASSERT_TRUE(walk.status.ok()) << walk.status.error_message();
  ASSERT_GE(walk.Count(topos::v1::NavigateEvent::kPlaceLearned), 2);
  const std::vector<topos::v1::Place> places = List("descriptors", topos::v1::PLACE_VIEW_FULL);
  ASSERT_FALSE(places.empty());
  for (const topos::v1::Place& place : places) {
    EXPECT_TRUE(place.thumbnail_jpeg().empty()) << place.name();
    EXPECT_FALSE(place.mean().empty());  // the full view it is
  }
}

}  // namespace
}  // namespace topos::testing
