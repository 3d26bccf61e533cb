// The record schema: key layouts (fixed-width lower-case hex, so key order
// is id order), and the typed reads over a real RocksDB store — session
// frames paged past the store's page and bounded by their session, corrupt
// records as DATA_LOSS, place events by number.
#include "server/map_records.h"

#include <memory>
#include <set>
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

TEST_F(MapRecordsStoreTest, AMapThatNeverLearnedHasNoMemoryState) {
  google::protobuf::Arena arena;
  auto state = ReadMemoryState(store_.get(), "m", &arena);
  ASSERT_TRUE(state.ok()) << state.status();
  EXPECT_EQ(*state, nullptr);
  topos::v1::MemoryState header;
  header.set_next_place_id(3);
  topos::v1::LearnedPlaceRecord second, first;
  second.set_leaf_index(1);
  first.set_leaf_index(0);
  Write({PutMemoryHeader(header), PutPlace(2, second), PutPlace(1, first),
         PutTreeNode(0, topos::v1::TreeNodeRecord())});
  state = ReadMemoryState(store_.get(), "m", &arena);
  ASSERT_TRUE(state.ok() && *state != nullptr) << state.status();
  EXPECT_EQ((*state)->GetArena(), &arena);
  EXPECT_EQ((*state)->next_place_id(), 3u);
  ASSERT_EQ((*state)->places_size(), 2);
  EXPECT_EQ((*state)->places(0).leaf_index(), 0u);  // leaf order
  EXPECT_EQ((*state)->nodes_size(), 1);
}

// The records are read a page at a time: a map of more records than a page
// (and exactly a multiple of it) reads back whole, in leaf order.
TEST_F(MapRecordsStoreTest, AMemoryOfManyPagesReadsBackWhole) {
  for (int places : {700, 512}) {
    const std::string map_id = "m" + std::to_string(places);
    topos::v1::Map map;
    map.set_name("maps/" + map_id);
    ASSERT_TRUE(store_->CreateMap(map_id, map, "").ok());
    storage::MapWriteBatch batch;
    batch.map_id = map_id;
    topos::v1::MemoryState header;
    header.set_next_place_id(places + 1);
    batch.writes.push_back(PutMemoryHeader(header));
    for (int i = 0; i < places; ++i) {
      topos::v1::LearnedPlaceRecord place;
      place.set_place_id(i + 1);
      place.set_leaf_index(places - 1 - i);  // leaf order is not key order
      batch.writes.push_back(PutPlace(i + 1, place));
      if (i + 1 < places) {
        topos::v1::TreeNodeRecord node;
        node.set_key(i);
        batch.writes.push_back(PutTreeNode(i, node));
      }
    }
    ASSERT_TRUE(store_->Write(batch).ok());
    google::protobuf::Arena arena;
    auto state = ReadMemoryState(store_.get(), map_id, &arena);
    ASSERT_TRUE(state.ok() && *state != nullptr) << state.status();
    ASSERT_EQ((*state)->places_size(), places);
    ASSERT_EQ((*state)->nodes_size(), places - 1);
    for (int i = 0; i < places; ++i) {
      EXPECT_EQ((*state)->places(i).leaf_index(), static_cast<uint32_t>(i));
      EXPECT_EQ((*state)->places(i).place_id(), static_cast<uint64_t>(places - i));
    }
    std::set<uint32_t> keys;
    for (const auto& node : (*state)->nodes()) keys.insert(node.key());
    EXPECT_EQ(keys.size(), static_cast<size_t>(places - 1));
  }
}

}  // namespace
}  // namespace topos::server::records
