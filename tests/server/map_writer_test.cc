// MapWriter on a real RocksDB store behind a fault-injecting one: a decision
// and everything it changed land in one batch; a failed write leaves the
// memory as stored (and the next write takes the ids the failed one would
// have); a writer that cannot rebuild itself refuses later writes; the
// event log's statistics survive a reload.
#include "server/map_writer.h"

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/map_config.h"
#include "core/subplaces.h"
#include "gtest/gtest.h"
#include "server/map_records.h"
#include "server/metrics.h"
#include "tests/support/faulty_map_store.h"
#include "tests/support/test_data.h"

namespace topos::server {
namespace {

using topos::testing::FaultyMapStore;
using topos::testing::ScratchDir;

class MapWriterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto rocks = storage::MapStore::Open((dir_.path() / "db").string(), {});
    ASSERT_TRUE(rocks.ok()) << rocks.status();
    store_ = std::make_unique<FaultyMapStore>(*std::move(rocks));
    options_ = DefaultPipelineOptions();
    topos::v1::Map map;
    map.set_name("maps/m");
    *map.mutable_config() = ResolvedConfig(options_);
    ASSERT_TRUE(store_->CreateMap("m", map, "").ok());
  }

  std::unique_ptr<MapWriter> Load() {
    auto writer = MapWriter::Load("m", options_.memory, store_.get(), &metrics_);
    EXPECT_TRUE(writer.ok()) << writer.status();
    return writer.ok() ? *std::move(writer) : nullptr;
  }

  // A place of 20 frames around a base vector of its own (distinct places
  // are far apart; the same `place` twice is the same place).
  DetectedPlace Place(int place, uint64_t first_frame = 1) const {
    const int length = options_.memory.descriptor_length;
    std::mt19937 rng(static_cast<unsigned>(place));
    std::uniform_real_distribution<float> base(0.0f, 1.0f);
    std::vector<float> centre(length);
    for (float& v : centre) v = base(rng);
    std::vector<uint64_t> ids;
    std::vector<std::vector<float>> descriptors;
    std::normal_distribution<float> noise(0.0f, 0.01f);
    for (int i = 0; i < 20; ++i) {
      std::vector<float> d = centre;
      for (float& v : d) v = std::max(0.0f, v + noise(rng));
      ids.push_back(first_frame + i);
      descriptors.push_back(std::move(d));
    }
    auto detected = PlaceFromDescriptors(std::move(ids), std::move(descriptors),
                                         options_.detector.max_outlier_cluster_size);
    EXPECT_TRUE(detected.ok()) << detected.status();
    return *std::move(detected);
  }

  static SessionWrite Session(const std::string& id, uint64_t last) {
    SessionWrite write;
    write.record.set_session_id(id);
    write.record.set_robot_id("robot");
    write.record.set_last_processed_sequence_number(last);
    return write;
  }

  ScratchDir dir_;
  std::unique_ptr<FaultyMapStore> store_;
  ServerMetrics metrics_{"test"};
  PipelineOptions options_;
};

TEST_F(MapWriterTest, ADecisionAndEverythingItChangedLandInOneBatch) {
  std::unique_ptr<MapWriter> writer = Load();
  ASSERT_NE(writer, nullptr);
  auto committed = writer->ObserveAndCommit(Place(1), "robot", Session("s", 20), 20);
  ASSERT_TRUE(committed.ok()) << committed.status();
  EXPECT_EQ(committed->decision.kind, DecisionKind::kLearned);
  EXPECT_EQ(committed->decision.place_id, 1u);
  EXPECT_EQ(committed->event.place_learned().place(), "maps/m/places/1");
  EXPECT_EQ(store_->writes(), 1);

  EXPECT_TRUE(
      store_->GetRecord("m", topos::v1::RECORD_KIND_PLACE, "0000000000000001")->has_value());
  EXPECT_TRUE(store_->GetRecord("m", topos::v1::RECORD_KIND_TREE, "header")->has_value());
  EXPECT_TRUE(store_->GetRecord("m", topos::v1::RECORD_KIND_SESSION, "s")->has_value());
  EXPECT_TRUE(
      store_->GetRecord("m", topos::v1::RECORD_KIND_EVENT, "0000000000000001")->has_value());
  auto map = store_->GetMap("m");
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->place_count(), 1);
  EXPECT_EQ(map->frame_count(), 20);
  EXPECT_EQ(writer->map().place_count(), 1);
}

TEST_F(MapWriterTest, AFailedWriteLeavesTheMemoryAsStored) {
  std::unique_ptr<MapWriter> writer = Load();
  ASSERT_NE(writer, nullptr);
  ASSERT_TRUE(writer->ObserveAndCommit(Place(1), "robot", Session("s", 20), 20).ok());

  store_->FailNthWrite(1);
  auto failed = writer->ObserveAndCommit(Place(2, 21), "robot", Session("s", 40), 20);
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(failed.status().code(), absl::StatusCode::kUnavailable);
  // The memory learned place 2, then was rebuilt from the store.
  EXPECT_EQ(writer->map().place_count(), 1);
  EXPECT_EQ(writer->map().frame_count(), 20);
  EXPECT_EQ(writer->ListPlaces(0, 10, topos::v1::PLACE_VIEW_BASIC)->size(), 1u);
  EXPECT_EQ(store_->GetRecord("m", topos::v1::RECORD_KIND_EVENT, "0000000000000002")->has_value(),
            false);

  // The retry takes the ids the failed write would have: place 2, event 2.
  auto retried = writer->ObserveAndCommit(Place(2, 21), "robot", Session("s", 40), 20);
  ASSERT_TRUE(retried.ok()) << retried.status();
  EXPECT_EQ(retried->decision.kind, DecisionKind::kLearned);
  EXPECT_EQ(retried->decision.place_id, 2u);
  EXPECT_TRUE(
      store_->GetRecord("m", topos::v1::RECORD_KIND_EVENT, "0000000000000002")->has_value());
  EXPECT_EQ(writer->map().frame_count(), 40);

  // And a writer loaded from the store sees exactly that.
  std::unique_ptr<MapWriter> reloaded = Load();
  ASSERT_NE(reloaded, nullptr);
  EXPECT_EQ(reloaded->map().place_count(), 2);
  EXPECT_EQ(reloaded->ListPlaces(0, 10, topos::v1::PLACE_VIEW_BASIC)->size(), 2u);
}

TEST_F(MapWriterTest, WritesPastTheByteBudgetFailAndChangeNothing) {
  std::unique_ptr<MapWriter> writer = Load();
  ASSERT_NE(writer, nullptr);
  store_->FailWritesAfterBytes(200);  // a session write fits, a learned place does not
  ASSERT_TRUE(writer->CommitSession(Session("s", 3), 3, /*sync=*/true).ok());
  auto failed = writer->ObserveAndCommit(Place(1), "robot", Session("s", 20), 17);
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(failed.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(writer->map().place_count(), 0);
  EXPECT_EQ(writer->map().frame_count(), 3);
  auto session = records::ReadSession(store_.get(), "m", "s");
  ASSERT_TRUE(session.ok() && session->has_value());
  EXPECT_EQ((*session)->last_processed_sequence_number(), 3u);
}

TEST_F(MapWriterTest, AWriterThatCannotRebuildItselfRefusesLaterWrites) {
  std::unique_ptr<MapWriter> writer = Load();
  ASSERT_NE(writer, nullptr);
  store_->FailNthWrite(1);
  store_->SetReadsFail(true);  // the rebuild after the failed write fails too
  auto failed = writer->ObserveAndCommit(Place(1), "robot", Session("s", 20), 20);
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(failed.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_NE(failed.status().message().find("refuses writes"), std::string::npos) << failed.status();

  store_->Heal();
  EXPECT_EQ(writer->CommitSession(Session("s", 20), 20, true).code(),
            absl::StatusCode::kUnavailable);
  EXPECT_EQ(writer->ObserveAndCommit(Place(1), "robot", Session("s", 20), 20).status().code(),
            absl::StatusCode::kUnavailable);
  EXPECT_EQ(store_->writes(), 0);
}

TEST_F(MapWriterTest, RecognitionsAndLearnTimesSurviveAReload) {
  std::unique_ptr<MapWriter> writer = Load();
  ASSERT_NE(writer, nullptr);
  // Enough distinct places for recognition, then place 1 again.
  for (int p = 1; p <= 4; ++p) {
    auto c = writer->ObserveAndCommit(Place(p, 20 * p), "robot", Session("s", 20 * p), 20);
    ASSERT_TRUE(c.ok()) << c.status();
    ASSERT_EQ(c->decision.kind, DecisionKind::kLearned);
  }
  auto again = writer->ObserveAndCommit(Place(1, 200), "other", Session("t", 220), 20);
  ASSERT_TRUE(again.ok()) << again.status();
  ASSERT_EQ(again->decision.kind, DecisionKind::kRecognized);
  ASSERT_EQ(again->decision.place_id, 1u);

  auto before = writer->GetPlace(1, topos::v1::PLACE_VIEW_BASIC);
  ASSERT_TRUE(before.ok());
  EXPECT_EQ(before->recognition_count(), 1);
  EXPECT_TRUE(before->has_create_time());
  EXPECT_EQ(before->contributing_robots_size(), 2);

  std::unique_ptr<MapWriter> reloaded = Load();
  ASSERT_NE(reloaded, nullptr);
  auto after = reloaded->GetPlace(1, topos::v1::PLACE_VIEW_FULL);
  ASSERT_TRUE(after.ok());
  EXPECT_EQ(after->recognition_count(), 1);
  EXPECT_EQ(after->create_time().seconds(), before->create_time().seconds());
  EXPECT_EQ(after->create_time().nanos(), before->create_time().nanos());
  EXPECT_EQ(reloaded->GetPlace(9, topos::v1::PLACE_VIEW_BASIC).status().code(),
            absl::StatusCode::kNotFound);
  // The next event continues the log.
  auto next = reloaded->ObserveAndCommit(Place(5, 300), "robot", Session("s", 320), 20);
  ASSERT_TRUE(next.ok());
  EXPECT_TRUE(
      store_->GetRecord("m", topos::v1::RECORD_KIND_EVENT, "0000000000000006")->has_value());
}

}  // namespace
}  // namespace topos::server
