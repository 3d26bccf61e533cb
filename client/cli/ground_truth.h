// GroundTruthScore: `topos-client stream --ground-truth` — the stream's place
// recognitions scored by the evaluation harness's counting rule
// (bench/lib/place_replay.h), and its place detection by the labels rule
// (bench/lib/place_detection_metrics.h) when the folder has labels.csv.
//
// What the map held before the stream comes from the server: every place
// in full view, its members' sequence numbers attributed to the traversal
// of its contributing robot. `references` say which folder each earlier
// robot streamed (ROBOT=FOLDER; frame i = sequence number i + 1, as
// topos-client sends). Places of robots without a reference count as
// places with no known frames (a recognition as one is counted false). A
// place holding frames of two referenced robots cannot be attributed
// (sequence numbers do not say whose): INVALID_ARGUMENT before streaming,
// except under "index", where frame i is the same spot in every traversal.
//
// The ground truth is a correspondence CSV whose columns are named after
// the traversal folders (GardensPoint's), or "index" (frame i of every
// traversal shows the same spot, as topos-sim renders one route).
//
// Thread-safety: not thread-safe; the stream's events are handed over once,
// after the stream.
#ifndef TOPOS_CLIENT_CLI_GROUND_TRUTH_H_
#define TOPOS_CLIENT_CLI_GROUND_TRUTH_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/lib/place_replay.h"
#include "bench/lib/traversal.h"
#include "client/navigation_client.h"
#include "topos/v1/navigate.pb.h"

namespace topos::client::cli {

struct GroundTruthOptions {
  std::string ground_truth;                       // CSV path or "index"
  int tolerance = 2;                              // frames, as topos-eval --tolerance
  std::string folder;                             // the folder being streamed
  std::map<std::string, std::string> references;  // robot -> folder
};

class GroundTruthScore {
 public:
  // Loads the folders and the ground truth and reads the map's places.
  // INVALID_ARGUMENT for unreadable inputs, the server's errors as they are.
  static absl::StatusOr<GroundTruthScore> Prepare(const GroundTruthOptions& options,
                                                  NavigationClient* client,
                                                  const std::string& map_id);

  // Scores the stream from its events. Readable lines and JSON members
  // for EventLog::PrintSummary.
  absl::Status Score(const std::vector<v1::NavigateEvent>& events);
  const std::string& lines() const { return lines_; }
  const std::string& json() const { return json_; }

 private:
  GroundTruthScore() = default;

  GroundTruthOptions options_;
  std::vector<bench::Traversal> traversals_;  // references, then the stream's
  bench::CorrespondenceTable table_ = bench::CorrespondenceTable::ByIndex({});
  std::vector<bench::PlaceDecisionRecord> prior_;  // the map before the stream
  std::map<std::string, uint64_t> place_ids_;
  int unreferenced_places_ = 0;
  std::string lines_, json_;
};

}  // namespace topos::client::cli

#endif  // TOPOS_CLIENT_CLI_GROUND_TRUTH_H_
