// What the server writes to RocksDB per frame and per learn, measured with
// topos_db_write_bytes_total over real loopback gRPC and a real RocksDB.
#include <cstdio>

#include "core/pipeline_options.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/loopback_server.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

// The server runs with checkpoint_interval = 4 (LoopbackOptions): a checkpoint
// every 4 frames, so a checkpoint that grows with the open place shows up
// quickly.
class SessionStorageTest : public LoopbackServerTest {
 protected:
  // Bytes written while one robot walks one place of `frames` coherent
  // frames (closed at the half-close, so it is learned), per frame.
  double BytesPerFrameOfOnePlace(const std::string& map_id, int frames) {
    const topos::v1::Map map = CreateTestMap(stub_.get(), map_id);
    const double before = MetricValue(*server_, "topos_db_write_bytes_total");
    SessionResult result = RunSession(stub_.get(), OpenFor(map.name(), "robot-" + map_id),
                                      SyntheticRun({0}, frames, 0, map.descriptor_fingerprint()));
    EXPECT_TRUE(result.status.ok()) << result.status.error_message();
    EXPECT_EQ(result.Count(NavigateEvent::kPlaceLearned), 1);
    const double bytes = MetricValue(*server_, "topos_db_write_bytes_total") - before;
    std::printf("one place of %d frames: %.0f bytes written, %.0f bytes per frame\n", frames, bytes,
                bytes / frames);
    return bytes / frames;
  }
};

// A checkpoint stores each held frame once, not the whole open place again:
// the bytes per frame of a 240-frame place are about those of a 40-frame
// place. (Serialising the detector with every frame of the open place on
// each checkpoint made them grow linearly: 4 frames per checkpoint and
// ~2.4 KB per frame gave ~60 KB per frame at 200 frames.)
TEST_F(SessionStorageTest, BytesPerFrameDoNotGrowWithTheOpenPlace) {
  const double short_place = BytesPerFrameOfOnePlace("short", 40);
  const double long_place = BytesPerFrameOfOnePlace("long", 240);
  // Per frame: its place view (756 floats, 3 KB) once with the session and
  // once with the learned place; the whole descriptor (1356 floats, 5.4 KB)
  // of `previous` inline in every checkpoint, i.e. every 4th frame; the
  // view-change detector's frames awaiting a decision (at most
  // 2 change_window - 1 whole descriptors) inline in every checkpoint too;
  // plus small per-frame records. Measured 2026-12-18: 14.9 KB per frame of
  // a 240-frame place (the waiting frames are written again in every
  // checkpoint; they could be stored once each, as the open place's are).
  const int waiting = 2 * DefaultPipelineOptions().detector.change_window - 1;
  EXPECT_LT(long_place, 4.0 * (2 * kGradientBlockLength + kExtendedDescriptorLength / 4 +
                               waiting * kExtendedDescriptorLength / 4) +
                            2000);
  EXPECT_LT(long_place, 1.5 * short_place)
      << "bytes per frame grow with the length of the open place";
}

}  // namespace
}  // namespace topos::testing
