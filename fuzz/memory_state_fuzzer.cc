// A place memory as loaded from RocksDB: bytes parsed as topos.v1.MemoryState
// (the header, place and tree-node records put together), then
// PlaceMemory::FromProto, which must refuse anything inconsistent.
//
// A memory that is accepted must also be usable: it re-serialises to a state
// that restores to the same bytes, and it answers Recognize and Observe for a
// place of its descriptor length without crashing.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/place_memory.h"

namespace {

void Check(bool condition) {
  if (!condition) std::abort();
}

// A 6-frame place of dimension `d` (two subplaces), values from `seed`.
topos::DetectedPlace SyntheticPlace(int d, uint32_t seed) {
  topos::DetectedPlace place;
  place.mean.assign(d, 0.0f);
  for (int f = 0; f < 6; ++f) {
    std::vector<float> descriptor(d);
    for (int i = 0; i < d; ++i) {
      seed = seed * 1664525u + 1013904223u;
      descriptor[i] = static_cast<float>(seed >> 8) / static_cast<float>(1 << 24);
      place.mean[i] += descriptor[i] / 6.0f;
    }
    place.frame_ids.push_back(1000 + f);
    place.descriptors.push_back(std::move(descriptor));
  }
  for (int s = 0; s < 2; ++s) {
    topos::Subplace subplace;
    subplace.mean.assign(d, 0.0f);
    for (int f = 3 * s; f < 3 * s + 3; ++f) {
      subplace.members.push_back(f);
      for (int i = 0; i < d; ++i) subplace.mean[i] += place.descriptors[f][i] / 3.0f;
    }
    place.subplaces.push_back(std::move(subplace));
  }
  return place;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  topos::v1::MemoryState state;
  if (!state.ParseFromArray(data, static_cast<int>(size))) return 0;
  absl::StatusOr<topos::PlaceMemory> memory = topos::PlaceMemory::FromProto(state);
  if (!memory.ok()) return 0;

  std::string bytes;
  Check(memory->ToProto().SerializeToString(&bytes));
  topos::v1::MemoryState again;
  Check(again.ParseFromString(bytes));
  absl::StatusOr<topos::PlaceMemory> restored = topos::PlaceMemory::FromProto(again);
  Check(restored.ok());
  std::string bytes_again;
  Check(restored->ToProto().SerializeToString(&bytes_again));
  Check(bytes == bytes_again);

  const int d = memory->options().descriptor_length;
  if (d > 4096) return 0;  // valid, but too slow to exercise per input
  const topos::DetectedPlace place = SyntheticPlace(d, static_cast<uint32_t>(size));
  (void)memory->Recognize(place);
  (void)memory->Observe(place, "fuzz");
  return 0;
}
