// Bad values found by trying them (issue 12), over real gRPC on loopback:
// each is refused with a status naming the field, and nothing after it is
// spoiled.
#include <cstdint>
#include <limits>
#include <memory>
#include <string>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/loopback_server.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

class ValidationRegressionsTest : public LoopbackServerTest {
 protected:
  grpc::Status CreateWithCamera(const std::string& id, double focal, int working_width,
                                topos::v1::Map* map) {
    grpc::ClientContext context;
    topos::v1::CreateMapRequest request;
    request.set_map_id(id);
    auto* camera = request.mutable_map()->mutable_config()->mutable_camera();
    if (focal > 0) camera->set_focal_length_pixels(focal);
    if (working_width > 0) camera->set_working_width(working_width);
    return stub_->CreateMap(&context, request, map);
  }
};

// A refused frame numbered 2^64 - 1 once moved the session's position
// there, and every later frame became DUPLICATE.
TEST_F(ValidationRegressionsTest, ARefusedFrameFarAheadDoesNotMoveThePosition) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "position");
  const auto walk = SyntheticRun({0, 1}, 20, 6, map.descriptor_fingerprint());
  std::vector<topos::v1::NavigateRequest> requests(1);
  *requests[0].mutable_open() = OpenFor(map.name(), "robot-p");
  for (size_t i = 0; i < walk.size(); ++i) {
    requests.emplace_back();
    *requests.back().mutable_frame() = walk[i];
    if (i == 4) {
      // Refused: a descriptor of the wrong fingerprint, numbered far ahead.
      requests.emplace_back();
      auto* bad = requests.back().mutable_frame();
      *bad = walk[i];
      bad->set_sequence_number(std::numeric_limits<uint64_t>::max());
      bad->mutable_precomputed_descriptor()->set_config_fingerprint(
          map.descriptor_fingerprint() + 1);
    }
  }
  const SessionResult result = RunRequests(stub_.get(), requests);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  int errors = 0, duplicates = 0, results = 0;
  uint64_t last_ack = 0;
  for (const NavigateEvent& event : result.events) {
    if (event.has_frame_error()) {
      ++errors;
      EXPECT_EQ(event.frame_error().sequence_number(), std::numeric_limits<uint64_t>::max());
    }
    if (event.has_frame_result()) {
      ++results;
      duplicates += event.frame_result().status() == topos::v1::FRAME_STATUS_DUPLICATE;
    }
    if (event.has_acknowledgement()) last_ack = event.acknowledgement().sequence_number();
  }
  EXPECT_EQ(errors, 1);
  EXPECT_EQ(results, static_cast<int>(walk.size()));
  EXPECT_EQ(duplicates, 0) << "frames after the refused one were taken for duplicates";
  EXPECT_EQ(last_ack, walk.back().sequence_number());
  EXPECT_EQ(result.Count(NavigateEvent::kPlaceLearned), 2);
}

// A refused frame that is the next one expected still counts as handled,
// so the acknowledgement covers it (a client need not resend it).
TEST_F(ValidationRegressionsTest, ARefusedNextFrameIsAcknowledged) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "next");
  auto walk = SyntheticRun({0}, 3, 0, map.descriptor_fingerprint());
  walk.back().mutable_precomputed_descriptor()->set_config_fingerprint(
      map.descriptor_fingerprint() + 1);
  const SessionResult result = RunSession(stub_.get(), OpenFor(map.name(), "robot-n"), walk);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  EXPECT_EQ(result.Count(NavigateEvent::kFrameError), 1);
  uint64_t last_ack = 0;
  for (const NavigateEvent& event : result.events) {
    if (event.has_acknowledgement()) last_ack = event.acknowledgement().sequence_number();
  }
  EXPECT_EQ(last_ack, 3u);
}

// Found by fuzzing (memory_state_fuzzer, RELIABILITY.md §12.1): descriptor
// values only had to be finite and >= 0, and a place of 1e20s made a squared
// distance infinite, so the SLINK insert aborted the whole server. Such
// frames are now refused by name, and the places around them still learn.
TEST_F(ValidationRegressionsTest, HugeDescriptorValuesAreRefusedAndTheServerLives) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "huge");
  auto walk = SyntheticRun({0, 1, 2}, 20, 6, map.descriptor_fingerprint());
  int huge = 0;
  for (topos::v1::Frame& frame : walk) {
    if (frame.sequence_number() < 21 || frame.sequence_number() > 40) continue;
    for (float& v : *frame.mutable_precomputed_descriptor()->mutable_values()) v = 1e20f * (v + 1);
    ++huge;
  }
  const SessionResult result = RunSession(stub_.get(), OpenFor(map.name(), "robot-h"), walk);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  int errors = 0;
  for (const NavigateEvent& event : result.events) {
    if (!event.has_frame_error()) continue;
    ++errors;
    EXPECT_EQ(event.frame_error().field(), "frame.precomputed_descriptor.values");
    EXPECT_NE(event.frame_error().message().find("must be finite and in [0, "), std::string::npos)
        << event.frame_error().message();
  }
  EXPECT_EQ(errors, huge);
  EXPECT_GE(result.Count(NavigateEvent::kPlaceLearned), 2);
  // The server still serves.
  grpc::ClientContext context;
  topos::v1::GetMapRequest request;
  request.set_name(map.name());
  topos::v1::Map got;
  EXPECT_TRUE(stub_->GetMap(&context, request, &got).ok());
}

// focal_length_pixels 1e308 was accepted and every frame then failed.
TEST_F(ValidationRegressionsTest, CameraValuesOutsideASaneRangeAreRefusedByName) {
  topos::v1::Map map;
  for (double focal : {1e308, 640.0 * 5.5, 1.0}) {
    const grpc::Status status = CreateWithCamera("camera", focal, 0, &map);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << focal;
    EXPECT_NE(status.error_message().find("focal_length"), std::string::npos)
        << status.error_message();
  }
  // The edge of the range works, frames included.
  const grpc::Status status = CreateWithCamera("camera", 640.0 * 5, 0, &map);
  ASSERT_TRUE(status.ok()) << status.error_message();
}

// The proto documented working_width up to 8192, CreateMap refused it
// ("filter bank size ... got 359"): the two now agree on 16..4096.
TEST_F(ValidationRegressionsTest, EveryDocumentedWorkingWidthIsAccepted) {
  topos::v1::Map map;
  for (int width : {16, 4096}) {
    const grpc::Status status = CreateWithCamera("width-" + std::to_string(width), 0, width, &map);
    EXPECT_TRUE(status.ok()) << width << ": " << status.error_message();
  }
  const grpc::Status status = CreateWithCamera("width-8192", 0, 8192, &map);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("working_width must be in [16, 4096]"), std::string::npos)
      << status.error_message();
}

}  // namespace
}  // namespace topos::testing
