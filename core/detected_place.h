// DetectedPlace and Subplace: the unit that place detection hands to the
// place memory (thesis §2.8.2, §3.4).
//
// Plain value types; not synchronised.
#ifndef TOPOS_CORE_DETECTED_PLACE_H_
#define TOPOS_CORE_DETECTED_PLACE_H_

#include <cstdint>
#include <vector>

namespace topos {

// A canonical view of a place: a cluster of its frames (thesis §3.4).
struct Subplace {
  // Indices into DetectedPlace::frame_ids / descriptors, ascending.
  std::vector<int> members;
  // Mean descriptor of the members.
  std::vector<float> mean;
};

// A place cut from one robot's stream: consecutive coherent frames between
// two valid temporal windows.
struct DetectedPlace {
  // Frame ids as given by the caller, in stream order.
  std::vector<uint64_t> frame_ids;
  // One descriptor per frame, parallel to frame_ids.
  std::vector<std::vector<float>> descriptors;
  // Mean of descriptors.
  std::vector<float> mean;
  // Subplaces; never empty for a place of at least one frame (a place whose
  // clusters are all too small keeps one subplace of all its frames).
  std::vector<Subplace> subplaces;
};

}  // namespace topos

#endif  // TOPOS_CORE_DETECTED_PLACE_H_
