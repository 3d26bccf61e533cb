// A robot session's place detector as stored: bytes parsed as
// topos.v1.PlaceDetectorState, then PlaceDetector::FromProto under the
// default options, which must refuse anything inconsistent.
//
// An accepted detector must round-trip through ToProto and keep working:
// it takes further frames and finishes without crashing.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/place_detector.h"
#include "topos/v1/detector_state.pb.h"

namespace {

void Check(bool condition) {
  if (!condition) std::abort();
}

topos::FrameFeatures Frame(int d, uint32_t seed) {
  topos::FrameFeatures features;
  features.descriptor.resize(d);
  for (float& v : features.descriptor) {
    seed = seed * 1664525u + 1013904223u;
    v = static_cast<float>(seed >> 8) / static_cast<float>(1 << 24);
  }
  features.value_mean = 0.5f;
  features.value_variance = 0.05f;
  return features;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const topos::PlaceDetectorOptions options;
  topos::v1::PlaceDetectorState state;
  if (!state.ParseFromArray(data, static_cast<int>(size))) return 0;
  absl::StatusOr<topos::PlaceDetector> detector = topos::PlaceDetector::FromProto(options, state);
  if (!detector.ok()) return 0;

  std::string bytes;
  Check(detector->ToProto().SerializeToString(&bytes));
  topos::v1::PlaceDetectorState again;
  Check(again.ParseFromString(bytes));
  Check(topos::PlaceDetector::FromProto(options, again).ok());

  uint64_t next_id = detector->frames_accepted() + 1000000;
  for (int i = 0; i < 3; ++i) {
    (void)detector->Push(next_id++, Frame(options.descriptor_length, static_cast<uint32_t>(i)));
  }
  (void)detector->Finish();
  return 0;
}
