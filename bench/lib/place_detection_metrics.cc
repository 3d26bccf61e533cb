#include "bench/lib/place_detection_metrics.h"

#include <filesystem>
#include <map>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace topos::bench {

std::vector<GroundTruthPlace> GroundTruthPlaces(const std::vector<std::string>& frame_labels) {
  std::vector<GroundTruthPlace> places;
  for (int i = 0; i < static_cast<int>(frame_labels.size()); ++i) {
    const std::string& label = frame_labels[i];
    if (label.empty()) continue;
    if (!places.empty() && places.back().last == i - 1 && places.back().label == label) {
      places.back().last = i;
    } else {
      places.push_back({label, i, i});
    }
  }
  return places;
}

bool IsCorrectDetection(const std::vector<int>& detected, const GroundTruthPlace& truth) {
  int overlap = 0;
  for (int f : detected) overlap += (f >= truth.first && f <= truth.last) ? 1 : 0;
  const int g = truth.size();
  // Integer forms of |D ∩ G| / |G| >= 0.5 and |D| / |G| <= 2.
  return 2 * overlap >= g && static_cast<int>(detected.size()) <= 2 * g && overlap > 0;
}

PlaceDetectionMetrics EvaluatePlaceDetection(const std::vector<std::vector<int>>& detected,
                                             const std::vector<std::string>& frame_labels) {
  const std::vector<GroundTruthPlace> truth = GroundTruthPlaces(frame_labels);
  PlaceDetectionMetrics m;
  m.detected = static_cast<int>(detected.size());
  m.ground_truth_places = static_cast<int>(truth.size());
  std::vector<bool> covered(truth.size(), false);
  for (const std::vector<int>& d : detected) {
    bool correct = false;
    for (size_t g = 0; g < truth.size(); ++g) {
      if (IsCorrectDetection(d, truth[g])) {
        correct = true;
        covered[g] = true;
      }
    }
    m.correct += correct ? 1 : 0;
  }
  for (bool c : covered) m.covered += c ? 1 : 0;
  m.precision = m.detected > 0 ? static_cast<double>(m.correct) / m.detected : 0.0;
  m.recall =
      m.ground_truth_places > 0 ? static_cast<double>(m.covered) / m.ground_truth_places : 0.0;
  return m;
}

absl::StatusOr<std::vector<std::string>> ParsePlaceLabels(
    const std::string& csv_text, const std::vector<std::string>& frame_names, int frame_count) {
  std::vector<std::string> lines = absl::StrSplit(csv_text, '\n', absl::SkipWhitespace());
  if (lines.empty()) return absl::InvalidArgumentError("labels CSV is empty");
  auto fields_of = [](const std::string& line) {
    std::vector<std::string> fields = absl::StrSplit(absl::StripSuffix(line, "\r"), ',');
    for (auto& f : fields) f = std::string(absl::StripAsciiWhitespace(f));
    return fields;
  };
  const std::vector<std::string> header = fields_of(lines[0]);
  int frame_column = -1, index_column = -1, label_column = -1;
  for (int c = 0; c < static_cast<int>(header.size()); ++c) {
    if (header[c] == "frame") frame_column = c;
    if (header[c] == "index") index_column = c;
    if (header[c] == "place_label") label_column = c;
  }
  if (label_column < 0) {
    return absl::InvalidArgumentError("labels CSV line 1: no 'place_label' column");
  }
  if (frame_column < 0 && index_column < 0) {
    return absl::InvalidArgumentError("labels CSV line 1: no 'frame' or 'index' column");
  }
  std::map<std::string, int> index_of_name;
  for (int i = 0; i < static_cast<int>(frame_names.size()); ++i) {
    index_of_name[std::filesystem::path(frame_names[i]).filename().string()] = i;
  }
  std::vector<std::string> labels(frame_count);
  for (size_t l = 1; l < lines.size(); ++l) {
    const std::vector<std::string> fields = fields_of(lines[l]);
    if (fields.size() != header.size()) {
      return absl::InvalidArgumentError(absl::StrCat("labels CSV line ", l + 1, ": ", fields.size(),
                                                     " fields, header has ", header.size()));
    }
    int index = -1;
    if (frame_column >= 0) {
      const std::string name = std::filesystem::path(fields[frame_column]).filename().string();
      if (auto it = index_of_name.find(name); it != index_of_name.end()) index = it->second;
    }
    if (index < 0 && index_column >= 0) {
      if (!absl::SimpleAtoi(fields[index_column], &index) || index < 0 || index >= frame_count) {
        return absl::InvalidArgumentError(absl::StrCat("labels CSV line ", l + 1, ": index '",
                                                       fields[index_column],
                                                       "' is not a frame of the traversal"));
      }
    }
    if (index < 0) {
      return absl::InvalidArgumentError(absl::StrCat("labels CSV line ", l + 1, ": no frame '",
                                                     fields[frame_column], "' in the traversal"));
    }
    labels[index] = fields[label_column];
  }
  return labels;
}

}  // namespace topos::bench
