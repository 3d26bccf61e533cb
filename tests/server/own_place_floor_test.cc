// The SVM-vote floor on a robot's own places (MapConfig
// memory.min_own_place_svm_votes, map default 0.01) over the real server:
// Navigate declines a recognition by the view correlation alone of a place
// the session's robot itself learned (it learns a duplicate instead), takes
// the same recognition of another robot's place, and Recognize, which has no
// robot, is not floored. With SVM γ = 1000 no query frame gets a vote
// (η = 0), so every score is the correlation ρ alone; SyntheticRun's places
// correlate ≈ 1 with themselves and little with each other, so rules 1-2
// (τ_r, margin) accept every revisit. The floor must survive a restart (the
// memory is restored from its stored state, not from the config).
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/loopback_server.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

// The coherency detector cuts SyntheticRun at its transitions; the best-place
// rule with the map defaults' τ_r and margins; no SVM votes. The band rule
// is off: it is not floored, and it would recognise the floored place by its
// frames' band (this test is about rules 1-2's floor).
topos::v1::MapConfig ViewOnlyConfig() {
  topos::v1::MapConfig config;
  config.mutable_detector()->set_segmentation(topos::v1::SEGMENTATION_COHERENCY);
  config.mutable_memory()->set_recognition_rule(topos::v1::RECOGNITION_RULE_BEST_PLACE);
  config.mutable_memory()->set_svm_gamma(1000.0);
  config.mutable_memory()->set_band_threshold(std::numeric_limits<double>::infinity());
  return config;
}

// The places a session learned, in order (one per detected place here), and
// the places it recognised.
struct Decisions {
  std::vector<std::string> learned;
  std::vector<std::string> recognized;
};

Decisions DecisionsOf(const SessionResult& run) {
  Decisions out;
  std::set<std::string> seen;
  for (const NavigateEvent& e : run.events) {
    if (e.has_place_learned() && seen.insert(e.place_learned().place()).second) {
      out.learned.push_back(e.place_learned().place());
    }
    if (e.has_place_recognized()) out.recognized.push_back(e.place_recognized().place());
  }
  return out;
}

class OwnPlaceFloorTest : public LoopbackServerTest {
 protected:
  // Robot "robot-a" walks places 0-3 on map `id`; returns the map and the
  // place learned for each.
  topos::v1::Map WalkFourPlaces(const std::string& id, const topos::v1::MapConfig& config,
                                std::vector<std::string>* places) {
    const topos::v1::Map map = CreateTestMap(stub_.get(), id, config);
    const SessionResult walk = RunSession(stub_.get(), OpenFor(map.name(), "robot-a"),
                                          SyntheticRun({0, 1, 2, 3}, 20, 6,
                                                       map.descriptor_fingerprint()));
    EXPECT_TRUE(walk.status.ok()) << walk.status.error_message();
    const Decisions d = DecisionsOf(walk);
    EXPECT_EQ(d.learned.size(), 4u);
    EXPECT_TRUE(d.recognized.empty());
    *places = d.learned;
    return map;
  }

  // A walk of place `pattern` alone by `robot`.
  Decisions Revisit(const topos::v1::Map& map, const std::string& robot, int pattern,
                    uint64_t first_sequence) {
    const SessionResult run =
        RunSession(stub_.get(), OpenFor(map.name(), robot),
                   SyntheticRun({pattern}, 20, 6, map.descriptor_fingerprint(), first_sequence));
    EXPECT_TRUE(run.status.ok()) << run.status.error_message();
    return DecisionsOf(run);
  }
};

TEST_F(OwnPlaceFloorTest, MapDefaultIsStoredWithTheMap) {
  const topos::v1::Map map = CreateTestMap(stub_.get(), "defaults");
  ASSERT_TRUE(map.config().memory().has_min_own_place_svm_votes());
  EXPECT_DOUBLE_EQ(map.config().memory().min_own_place_svm_votes(), 0.01);
}

TEST_F(OwnPlaceFloorTest, OwnPlaceByViewAloneIsLearnedAnotherRobotsIsRecognised) {
  std::vector<std::string> places;
  const topos::v1::Map map = WalkFourPlaces("floored", ViewOnlyConfig(), &places);
  ASSERT_EQ(places.size(), 4u);
  EXPECT_DOUBLE_EQ(map.config().memory().min_own_place_svm_votes(), 0.01);
  // A restart: the map's memory is restored from its stored state, which
  // must carry the floor.
  server_.reset();
  ASSERT_NO_FATAL_FAILURE(StartServer(LoopbackOptions(data_dir())));

  // Another robot: its place 0 is robot-a's place 0, by ρ alone.
  const Decisions b = Revisit(map, "robot-b", 0, 10000);
  EXPECT_EQ(b.recognized, std::vector<std::string>{places[0]});
  EXPECT_TRUE(b.learned.empty());

  // robot-a back at its own place 2: the same evidence is declined, and a
  // duplicate is learned (nothing merged).
  const Decisions a = Revisit(map, "robot-a", 2, 20000);
  EXPECT_TRUE(a.recognized.empty());
  ASSERT_EQ(a.learned.size(), 1u);
  EXPECT_EQ(std::set<std::string>(places.begin(), places.end()).count(a.learned[0]), 0u);

  // Recognize has no robot, so the floor is not applied: place 3 (only
  // robot-a's) is recognised by ρ alone.
  grpc::ClientContext context;
  topos::v1::RecognizeRequest request;
  request.set_map(map.name());
  for (const auto& frame : SyntheticRun({3}, 20, 0, map.descriptor_fingerprint(), 30000)) {
    *request.add_frames() = frame;
  }
  topos::v1::RecognizeResponse response;
  const grpc::Status status = stub_->Recognize(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(response.recognized());
  EXPECT_EQ(response.place(), places[3]);
}

// The control: the same walk with the floor off recognises robot-a's own
// place (the evidence alone would have merged it).
TEST_F(OwnPlaceFloorTest, FloorOffRecognisesTheOwnPlace) {
  topos::v1::MapConfig config = ViewOnlyConfig();
  config.mutable_memory()->set_min_own_place_svm_votes(0.0);
  std::vector<std::string> places;
  const topos::v1::Map map = WalkFourPlaces("unfloored", config, &places);
  ASSERT_EQ(places.size(), 4u);
  EXPECT_EQ(map.config().memory().min_own_place_svm_votes(), 0.0);
  const Decisions a = Revisit(map, "robot-a", 2, 20000);
  EXPECT_EQ(a.recognized, std::vector<std::string>{places[2]});
  EXPECT_TRUE(a.learned.empty());
}

TEST_F(OwnPlaceFloorTest, OutOfRangeFloorIsRejectedNamingTheField) {
  for (double bad : {-0.5, 2.0}) {
    grpc::ClientContext context;
    topos::v1::CreateMapRequest request;
    request.set_map_id("bad-floor");
    request.mutable_map()->mutable_config()->mutable_memory()->set_min_own_place_svm_votes(bad);
    topos::v1::Map map;
    const grpc::Status status = stub_->CreateMap(&context, request, &map);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(status.error_message().find("map.config.memory.min_own_place_svm_votes"),
              std::string::npos)
        << status.error_message();
  }
}

}  // namespace
}  // namespace topos::testing
