// PlaceMemory::Query, the validated and preprocessed form of a DetectedPlace
// that recognition, learning and merging share. Internal to
// core/place_memory*.cc; not part of the API.
#ifndef TOPOS_CORE_PLACE_MEMORY_QUERY_H_
#define TOPOS_CORE_PLACE_MEMORY_QUERY_H_

#include <string_view>
#include <vector>

#include "Eigen/Core"
#include "core/detected_place.h"
#include "core/place_memory.h"

namespace topos {

// A validated DetectedPlace with everything recognition needs precomputed.
struct PlaceMemory::Query {
  const DetectedPlace* place = nullptr;
  std::vector<float> mean;  // of all frames
  struct Sub {
    std::vector<int> members;
    double weight = 0.0;  // |D_j| / Σ|D_j|
    std::vector<float> mean;
    std::vector<double> z;  // standardised mean
    int offset = 0;         // first column in `scaled`
  };
  std::vector<Sub> subs;
  // Scaled frames of every subplace, subplace after subplace.
  Eigen::MatrixXd scaled;
  float min_value = 0.0f;
  float max_value = 0.0f;
  // The observing robot (Observe; empty for Recognize):
  // min_own_place_svm_votes applies to the places it contributed to.
  std::string_view robot_id;
};

// 0, 1, ..., count - 1: the frames of a whole place.
inline std::vector<int> AllFrames(int count) {
  std::vector<int> all(count);
  for (int i = 0; i < count; ++i) all[i] = i;
  return all;
}

}  // namespace topos

#endif  // TOPOS_CORE_PLACE_MEMORY_QUERY_H_
