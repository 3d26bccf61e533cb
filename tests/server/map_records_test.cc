// The record schema: key layouts (fixed-width lower-case hex, so key order
// is id order), and the typed reads over a real RocksDB store — session
// frames paged past the store's page and bounded by their session, corrupt
// records as DATA_LOSS, place events by number.
#include "server/map_records.h"

#include <memory>
#include <utility>
#include <vector>
#include <string>

#include "gtest/gtest.h"
#include "tests/support/test_data.h"

namespace topos::server::records {
namespace {

using topos::testing::ScratchDir;

TEST(MapRecordsTest, KeysAreFixedWidthHexSoKeyOrderIsIdOrder) {
  EXPECT_EQ(PutPlace(0x1f, {}).key, "000000000000001f");
  EXPECT_EQ(PutPlace(0x1f, {}).kind, topos::v1::RECORD_KIND_PLACE);
  EXPECT_EQ(PutTreeNode(3, {}).key, "node/00000003");
  EXPECT_EQ(PutTreeNode(3, {}).kind, topos::v1::RECORD_KIND_TREE);
  EXPECT_EQ(PutMemoryHeader({}).key, "header");
  EXPECT_EQ(PutEvent(10, {}).key, "000000000000000a");
  EXPECT_EQ(PutEvent(10, {}).kind, topos::v1::RECORD_KIND_EVENT);
  topos::v1::SessionRecord session;
  session.set_session_id("abc");
  EXPECT_EQ(PutSession(session).key, "abc");
  topos::v1::DetectorFrame frame;
  frame.set_frame_id(255);
  frame.add_values(1.5f);
  const storage::RecordWrite put = PutSessionFrame("abc", frame);
  EXPECT_EQ(put.kind, topos::v1::RECORD_KIND_SESSION);
  EXPECT_EQ(put.key, "abc/frame/00000000000000ff");
  EXPECT_EQ(put.value, frame.SerializeAsString());
  const storage::RecordWrite del = DeleteSessionFrame("abc", 255);
  EXPECT_EQ(del.key, put.key);
  EXPECT_FALSE(del.value.has_value());
  EXPECT_LT(PutPlace(9, {}).key, PutPlace(10, {}).key);
}

class MapRecordsStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = storage::MapStore::Open((dir_.path() / "db").string(), {});
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    topos::v1::Map map;
    map.set_name("maps/m");
    ASSERT_TRUE(store_->CreateMap("m", map, "").ok());
  }
  void Write(std::vector<storage::RecordWrite> writes) {
    storage::MapWriteBatch batch;
    batch.map_id = "m";
    batch.writes = std::move(writes);
    ASSERT_TRUE(store_->Write(batch).ok());
  }
  ScratchDir dir_;
  std::unique_ptr<storage::MapStore> store_;
};

TEST_F(MapRecordsStoreTest, SessionFramesArePagedAndBoundedByTheirSession) {
  std::vector<storage::RecordWrite> writes;
  for (uint64_t id = 1; id <= 600; ++id) {  // more than one page of the store
    topos::v1::DetectorFrame frame;
    frame.set_frame_id(id);
    frame.add_values(static_cast<float>(id));
    writes.push_back(PutSessionFrame("s", frame));
  }
  topos::v1::DetectorFrame other;
  other.set_frame_id(1);
  writes.push_back(PutSessionFrame("s2", other));  // sorts right after s's frames
  topos::v1::SessionRecord record;
  record.set_session_id("s");
  writes.push_back(PutSession(record));
  Write(std::move(writes));

  auto frames = ReadSessionFrames(store_.get(), "m", "s");
  ASSERT_TRUE(frames.ok()) << frames.status();
  ASSERT_EQ(frames->size(), 600u);
  EXPECT_EQ(frames->begin()->first, 1u);
  EXPECT_EQ(frames->rbegin()->first, 600u);
  EXPECT_EQ(frames->at(300).values(0), 300.0f);
  auto others = ReadSessionFrames(store_.get(), "m", "s2");
  ASSERT_TRUE(others.ok());
  EXPECT_EQ(others->size(), 1u);
  auto none = ReadSessionFrames(store_.get(), "m", "t");
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());

  auto session = ReadSession(store_.get(), "m", "s");
  ASSERT_TRUE(session.ok() && session->has_value());
  EXPECT_EQ((*session)->session_id(), "s");
  auto missing = ReadSession(store_.get(), "m", "nobody");
  ASSERT_TRUE(missing.ok());
  EXPECT_FALSE(missing->has_value());
}

TEST_F(MapRecordsStoreTest, AFrameRecordThatIsNotItsKeysFrameIsDataLoss) {
  topos::v1::DetectorFrame frame;
  frame.set_frame_id(7);
  storage::RecordWrite write = PutSessionFrame("s", frame);
  frame.set_frame_id(8);  // the value says another frame
  write.value = frame.SerializeAsString();
  Write({write});
  auto frames = ReadSessionFrames(store_.get(), "m", "s");
  EXPECT_EQ(frames.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(frames.status().message().find("s/frame/0000000000000007"), std::string::npos)
      << frames.status();

  Write({{topos::v1::RECORD_KIND_SESSION, "u", std::string("\xff\xff\xff", 3)}});
  EXPECT_EQ(ReadSession(store_.get(), "m", "u").status().code(), absl::StatusCode::kDataLoss);
}

TEST_F(MapRecordsStoreTest, PlaceEventsComeBackByNumberInEventOrder) {
  topos::v1::NavigateEvent learned;
  learned.mutable_place_learned()->set_place("maps/m/places/12");
  learned.mutable_event_time()->set_seconds(1000);
  topos::v1::NavigateEvent recognized;
  recognized.mutable_place_recognized()->set_place("maps/m/places/12");
  topos::v1::NavigateEvent unnamed;
  unnamed.mutable_place_recognized()->set_place("not a place");
  Write({PutEvent(2, recognized), PutEvent(1, learned), PutEvent(3, unnamed)});
  auto events = ReadPlaceEvents(store_.get(), "m");
  ASSERT_TRUE(events.ok()) << events.status();
  ASSERT_EQ(events->size(), 2u);
  EXPECT_EQ((*events)[0].event_id, 1u);
  EXPECT_TRUE((*events)[0].learned);
  EXPECT_EQ((*events)[0].place_id, 12u);
  EXPECT_EQ((*events)[0].event_time.seconds(), 1000);
  EXPECT_EQ((*events)[1].event_id, 2u);
  EXPECT_FALSE((*events)[1].learned);
}

// A memory of `places` places (2 frames of 8 values each), learned at once.
PlaceMemory SmallMemory(int places) {
  PlaceMemoryOptions options;
  options.descriptor_length = 8;
  absl::StatusOr<PlaceMemory> memory = PlaceMemory::Create(options);
  EXPECT_TRUE(memory.ok()) << memory.status();
  std::vector<DetectedPlace> detected(places);
  uint32_t x = 7;
  for (int i = 0; i < places; ++i) {
    for (int f = 0; f < 2; ++f) {
      std::vector<float> v(8);
      for (float& value : v) {
        x = x * 1103515245u + 12345u;
        value = static_cast<float>(i % 17) + static_cast<float>(x >> 16) / 65536.0f;
      }
      detected[i].frame_ids.push_back(static_cast<uint64_t>(i) * 10 + f);
      detected[i].descriptors.push_back(std::move(v));
    }
    Subplace both;
    both.members = {0, 1};
    detected[i].subplaces.push_back(std::move(both));
  }
  EXPECT_TRUE(memory->BulkLearn(detected, "robot").ok());
  return *std::move(memory);
}

// The records the server writes for `memory`: one per place and node, and
// the header.
std::vector<storage::RecordWrite> MemoryRecords(const PlaceMemory& memory) {
  std::vector<storage::RecordWrite> writes;
  topos::v1::MemoryState header = memory.ToProto();
  header.clear_places();
  header.clear_nodes();
  writes.push_back(PutMemoryHeader(header));
  for (const LearnedPlace& p : memory.places()) writes.push_back(PutPlace(p.id, *memory.PlaceRecord(p.id)));
  for (int k = 0; k < memory.tree().internal_count(); ++k) {
    writes.push_back(PutTreeNode(k, *memory.NodeRecord(k)));
  }
  return writes;
}

TEST_F(MapRecordsStoreTest, AMapThatNeverLearnedHasNoMemory) {
  auto stored = ReadMemory(store_.get(), "m");
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_FALSE(stored->has_value());
}

// Restored a page of records at a time (more places than a page, and
// exactly a multiple of it), the memory is the one that was written.
TEST_F(MapRecordsStoreTest, AStoredMemoryOfManyPagesReadsBackEqual) {
  for (int places : {700, 512, 3}) {
    const std::string map_id = "m" + std::to_string(places);
    topos::v1::Map map;
    map.set_name("maps/" + map_id);
    ASSERT_TRUE(store_->CreateMap(map_id, map, "").ok());
    const PlaceMemory memory = SmallMemory(places);
    storage::MapWriteBatch batch;
    batch.map_id = map_id;
    batch.writes = MemoryRecords(memory);
    ASSERT_TRUE(store_->Write(batch).ok());
    auto stored = ReadMemory(store_.get(), map_id);
    ASSERT_TRUE(stored.ok() && stored->has_value()) << stored.status();
    EXPECT_EQ((*stored)->memory.ToProto().SerializeAsString(),
              memory.ToProto().SerializeAsString());
    EXPECT_EQ((*stored)->header.places_size(), 0);
    EXPECT_EQ((*stored)->header.next_place_id(), static_cast<uint64_t>(places) + 1);
  }
}

TEST_F(MapRecordsStoreTest, AnInconsistentStoredMemoryIsDataLossNamingTheMap) {
  const PlaceMemory memory = SmallMemory(4);
  std::vector<storage::RecordWrite> writes = MemoryRecords(memory);
  writes.erase(writes.begin() + 4);  // the last place
  Write(writes);
  auto stored = ReadMemory(store_.get(), "m");
  EXPECT_EQ(stored.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(stored.status().message().find("stored memory of map m is inconsistent"),
            std::string::npos)
      << stored.status();
  Write({{topos::v1::RECORD_KIND_PLACE, PutPlace(2, {}).key, std::string("\xff\xff")}});
  stored = ReadMemory(store_.get(), "m");
  EXPECT_EQ(stored.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(stored.status().message().find("0000000000000002 does not parse"), std::string::npos)
      << stored.status();
}

}  // namespace
}  // namespace topos::server::records
