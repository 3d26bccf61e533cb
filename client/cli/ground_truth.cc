#include "client/cli/ground_truth.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "bench/lib/event_decisions.h"
#include "bench/lib/place_detection_metrics.h"

namespace topos::client::cli {
namespace {

absl::StatusOr<std::string> ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  if (!in) return absl::InvalidArgumentError(absl::StrCat("--ground-truth: cannot read ", path));
  return text.str();
}

}  // namespace

absl::StatusOr<GroundTruthScore> GroundTruthScore::Prepare(const GroundTruthOptions& options,
                                                           NavigationClient* client,
                                                           const std::string& map_id) {
  GroundTruthScore score;
  score.options_ = options;
  if (options.tolerance < 0) return absl::InvalidArgumentError("--tolerance must be >= 0");
  if (options.folder.empty()) {
    return absl::InvalidArgumentError("--ground-truth needs an image folder (--images)");
  }
  std::map<std::string, int> traversal_of_robot;
  for (const auto& [robot, folder] : options.references) {
    absl::StatusOr<bench::Traversal> t = bench::LoadTraversal(folder);
    if (!t.ok())
      return absl::InvalidArgumentError(
          absl::StrCat("--reference ", robot, ": ", t.status().message()));
    traversal_of_robot[robot] = static_cast<int>(score.traversals_.size());
    score.traversals_.push_back(*std::move(t));
  }
  absl::StatusOr<bench::Traversal> streamed = bench::LoadTraversal(options.folder);
  if (!streamed.ok()) return absl::InvalidArgumentError(std::string(streamed.status().message()));
  score.traversals_.push_back(*std::move(streamed));

  if (options.ground_truth == "index") {
    std::vector<int> sizes;
    for (const bench::Traversal& t : score.traversals_) sizes.push_back(t.size());
    score.table_ = bench::CorrespondenceTable::ByIndex(sizes);
  } else {
    absl::StatusOr<std::string> text = ReadText(options.ground_truth);
    if (!text.ok()) return text.status();
    absl::StatusOr<bench::CorrespondenceTable> table =
        bench::CorrespondenceTable::FromCsv(*text, score.traversals_);
    if (!table.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--ground-truth ", options.ground_truth, ": ", table.status().message(),
                       " (columns must be named after the folders: the streamed one and each "
                       "--reference)"));
    }
    score.table_ = *std::move(table);
  }

  // The map before the stream, as learned records in place order.
  absl::StatusOr<std::vector<v1::Place>> places = client->ListPlaces(map_id, v1::PLACE_VIEW_FULL);
  if (!places.ok()) return places.status();
  for (const v1::Place& place : *places) {
    std::vector<std::string> referenced;
    for (const std::string& robot : place.contributing_robots()) {
      if (traversal_of_robot.count(robot) > 0) referenced.push_back(robot);
    }
    // Under "index" frame i of every traversal is the same spot, so a place
    // of several referenced robots needs no attribution: sequence number
    // i + 1 is frame i whoever sent it.
    const bool by_index = options.ground_truth == "index";
    if (referenced.size() > 1 && !by_index) {
      return absl::InvalidArgumentError(absl::StrCat(
          place.name(), " holds frames of robots ", absl::StrJoin(referenced, " and "),
          "; sequence numbers do not say whose, so --ground-truth cannot attribute them"));
    }
    bench::PlaceDecisionRecord record;
    record.recognized = false;
    record.place_id =
        score.place_ids_.emplace(place.name(), score.place_ids_.size() + 1).first->second;
    if (referenced.empty() ||
        static_cast<int>(referenced.size()) < place.contributing_robots_size()) {
      // Frames of unknown origin: the place takes part with none.
      ++score.unreferenced_places_;
      record.traversal = 0;
    } else {
      const int t = traversal_of_robot[referenced[0]];
      record.traversal = t;
      for (const v1::PlaceMember& member : place.members()) {
        const int frame = static_cast<int>(member.sequence_number()) - 1;
        if (frame >= 0 && frame < score.traversals_[t].size()) record.frames.push_back(frame);
      }
    }
    score.prior_.push_back(std::move(record));
  }
  return score;
}

absl::Status GroundTruthScore::Score(const std::vector<v1::NavigateEvent>& events) {
  const int current = static_cast<int>(traversals_.size()) - 1;
  absl::StatusOr<std::vector<bench::PlaceDecisionRecord>> streamed =
      bench::DecisionsFromEvents(events, current, traversals_[current].size(), &place_ids_);
  if (!streamed.ok()) return streamed.status();
  std::vector<bench::PlaceDecisionRecord> records = prior_;
  records.insert(records.end(), streamed->begin(), streamed->end());
  bench::ScoreDecisionsInOrder(table_, current, options_.tolerance, &records);
  const bench::PlaceMetrics m = bench::CountRecognitions(records, current);
  lines_ = absl::StrFormat(
      "ground truth (%s, tolerance %d): %d place%s on this traversal, %d with a counterpart in "
      "the map; %d recognition%s: %d true, %d false; precision %.2f, recall %.2f\n",
      options_.ground_truth == "index"
          ? std::string("frame i = frame i")
          : std::filesystem::path(options_.ground_truth).filename().string(),
      options_.tolerance, m.revisit_places, m.revisit_places == 1 ? "" : "s", m.with_counterpart,
      m.recognitions, m.recognitions == 1 ? "" : "s", m.true_recognitions, m.false_recognitions,
      m.precision, m.recall);
  if (unreferenced_places_ > 0) {
    absl::StrAppend(&lines_, "  (", unreferenced_places_,
                    " earlier places hold frames of robots without --reference: they count as "
                    "having no counterpart)\n");
  }
  json_ = absl::StrFormat(
      "\"groundTruth\":{\"places\":%d,\"withCounterpart\":%d,\"recognitions\":%d,"
      "\"trueRecognitions\":%d,\"falseRecognitions\":%d,\"precision\":%.4f,\"recall\":%.4f",
      m.revisit_places, m.with_counterpart, m.recognitions, m.true_recognitions,
      m.false_recognitions, m.precision, m.recall);
  const bench::Traversal& t = traversals_[current];
  if (!t.place_labels.empty()) {
    std::vector<std::vector<int>> detected;
    for (const bench::PlaceDecisionRecord& r : *streamed) detected.push_back(r.frames);
    const bench::PlaceDetectionMetrics d = bench::EvaluatePlaceDetection(detected, t.place_labels);
    absl::StrAppend(&lines_, absl::StrFormat("place detection (labels.csv): %d detected, %d "
                                             "correct; %d labelled places, %d covered; "
                                             "precision %.2f, recall %.2f\n",
                                             d.detected, d.correct, d.ground_truth_places,
                                             d.covered, d.precision, d.recall));
    absl::StrAppend(
        &json_,
        absl::StrFormat(
            ",\"detection\":{\"detected\":%d,\"correct\":%d,\"labelledPlaces\":%d,\"covered\":%d,"
            "\"precision\":%.4f,\"recall\":%.4f}",
            d.detected, d.correct, d.ground_truth_places, d.covered, d.precision, d.recall));
  }
  absl::StrAppend(&json_, "}");
  return absl::OkStatus();
}

}  // namespace topos::client::cli
