#include "bench/lib/server_replay.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "base/status_macros.h"
#include "bench/lib/event_decisions.h"
#include "client/navigation_client.h"
#include "core/image_header.h"
#include "opencv2/imgcodecs.hpp"

namespace topos::bench {
namespace {

// The bytes of frame `index`: its file, or a PNG of the in-memory frame.
absl::StatusOr<std::string> EncodedFrame(const Traversal& t, int index) {
  if (!t.frames.empty() || t.site != nullptr || !t.transform.identity()) {
    // In memory, rendered or transformed: a PNG of what DecodeFrame gives.
    TOPOS_ASSIGN_OR_RETURN(cv::Mat image, DecodeFrame(t, index));
    std::vector<uchar> png;
    bool ok = false;
    try {
      ok = cv::imencode(".png", image, png);
    } catch (const cv::Exception& e) {
      ok = false;
    }
    if (!ok) {
      return absl::InvalidArgumentError(
          absl::StrCat("traversal ", t.name, ": cannot encode frame ", index));
    }
    return std::string(png.begin(), png.end());
  }
  std::ifstream in(t.frame_paths[index], std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  if (!in) {
    return absl::InvalidArgumentError(
        absl::StrCat("traversal ", t.name, ": cannot read ", t.frame_paths[index]));
  }
  return bytes.str();
}

// One session's events, added by the session's reader thread. Thread-safe.
class SessionEvents {
 public:
  void Add(const v1::NavigateEvent& event) ABSL_LOCKS_EXCLUDED(mutex_) {
    absl::MutexLock lock(&mutex_);
    events_.push_back(event);
  }
  // Every event added so far, in order; the collection is left empty.
  std::vector<v1::NavigateEvent> Take() ABSL_LOCKS_EXCLUDED(mutex_) {
    absl::MutexLock lock(&mutex_);
    return std::move(events_);
  }

 private:
  absl::Mutex mutex_;
  std::vector<v1::NavigateEvent> events_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace

absl::StatusOr<EvaluationReport> RunServerEvaluation(const std::vector<Traversal>& learn,
                                                     const std::vector<Traversal>& revisit,
                                                     const CorrespondenceTable& ground_truth,
                                                     int tolerance,
                                                     const ServerReplayOptions& options) {
  if (learn.empty() || revisit.empty()) {
    return absl::InvalidArgumentError("at least one learn and one revisit traversal are needed");
  }
  if (tolerance < 0) return absl::InvalidArgumentError("tolerance must be >= 0");
  std::vector<const Traversal*> all;
  for (const Traversal& t : learn) all.push_back(&t);
  for (const Traversal& t : revisit) all.push_back(&t);
  if (ground_truth.traversal_count() != static_cast<int>(all.size())) {
    return absl::InvalidArgumentError("ground truth and traversals disagree in number");
  }
  const int first_revisit = static_cast<int>(learn.size());

  TOPOS_ASSIGN_OR_RETURN(std::unique_ptr<client::NavigationClient> client,
                         client::NavigationClient::Create(options.target, [&] {
                           client::ClientOptions client_options;
                           client_options.security = options.security;
                           return client_options;
                         }()));
  absl::StatusOr<v1::Map> got = client->GetOrCreateMap(options.map_id, options.config);
  if (!got.ok()) {
    return absl::Status(got.status().code(),
                        absl::StrCat("server ", options.target, ": map ", options.map_id, ": ",
                                     got.status().message()));
  }
  const v1::Map& map = *got;
  if (map.place_count() != 0) {
    return absl::AlreadyExistsError(absl::StrCat("map ", options.map_id, " already holds ",
                                                 map.place_count(),
                                                 " places; give a new --server-map"));
  }

  EvaluationReport report;
  report.illumination = options.illumination;
  report.tau_r = options.tau_r;
  report.subplaces = options.subplaces;
  report.tolerance = tolerance;
  for (const Traversal& t : learn) report.learn_names.push_back(t.name);
  for (const Traversal& t : revisit) report.revisit_names.push_back(t.name);
  std::vector<double> processing_seconds;
  std::map<std::string, uint64_t> place_ids;  // server place name -> report id

  for (int t = 0; t < static_cast<int>(all.size()); ++t) {
    SessionEvents collected;
    TOPOS_ASSIGN_OR_RETURN(
        std::unique_ptr<client::NavigateStream> session,
        client->OpenSession(options.map_id, absl::StrCat("eval-", t),
                            [&collected](const v1::NavigateEvent& e) { collected.Add(e); }));
    for (int f = 0; f < all[t]->size(); ++f) {
      TOPOS_ASSIGN_OR_RETURN(std::string bytes, EncodedFrame(*all[t], f));
      absl::StatusOr<ImageHeader> header = ReadImageHeader(bytes);
      if (!header.ok()) {
        return absl::InvalidArgumentError(absl::StrCat("traversal ", all[t]->name, " frame ", f,
                                                       ": ", header.status().message()));
      }
      v1::Frame frame;
      frame.set_sequence_number(f + 1);
      v1::EncodedImage* image = frame.mutable_encoded_image();
      image->set_data(std::move(bytes));
      image->set_width(static_cast<int>(header->width));
      image->set_height(static_cast<int>(header->height));
      if (absl::Status s = session->Send(frame); !s.ok()) {
        return absl::Status(s.code(), absl::StrCat("server ", options.target, ": traversal ",
                                                   all[t]->name, " frame ", f, ": ", s.message()));
      }
    }
    if (absl::Status s = session->Finish(); !s.ok()) {
      return absl::Status(s.code(), absl::StrCat("server ", options.target, ": traversal ",
                                                 all[t]->name, ": ", s.message()));
    }
    session.reset();  // joins the reader: no event is added after this
    const std::vector<v1::NavigateEvent> events = collected.Take();

    for (const v1::NavigateEvent& e : events) {
      if (e.has_frame_error()) {
        return absl::InvalidArgumentError(
            absl::StrCat("traversal ", all[t]->name, " frame ",
                         static_cast<int64_t>(e.frame_error().sequence_number()) - 1,
                         ": server: ", e.frame_error().message()));
      }
      if (e.has_frame_result()) {
        const google::protobuf::Duration& d = e.frame_result().processing_time();
        processing_seconds.push_back(static_cast<double>(d.seconds()) + 1e-9 * d.nanos());
      }
    }
    absl::StatusOr<std::vector<PlaceDecisionRecord>> records =
        DecisionsFromEvents(events, t, all[t]->size(), &place_ids);
    if (!records.ok()) {
      return absl::Status(records.status().code(),
                          absl::StrCat(all[t]->name, ": ", records.status().message()));
    }
    for (PlaceDecisionRecord& record : *records) report.decisions.push_back(std::move(record));
  }

  ScoreDecisionsInOrder(ground_truth, first_revisit, tolerance, &report.decisions);
  report.places = CountRecognitions(report.decisions, first_revisit);
  report.places.learned_places = static_cast<int>(place_ids.size());
  for (int t = 0; t < static_cast<int>(all.size()); ++t) {
    if (t >= first_revisit) {
      PlaceMetrics m = CountRecognitions(report.decisions, first_revisit, t);
      m.learned_places = report.places.learned_places;
      report.places_per_revisit.push_back(m);
    }
    report.counts.push_back(
        CountTraversal(report.decisions, t, all[t]->name, /*learn=*/t < first_revisit));
    if (!all[t]->place_labels.empty()) {
      std::vector<std::vector<int>> frames;
      for (const PlaceDecisionRecord& d : report.decisions) {
        if (d.traversal == t) frames.push_back(d.frames);
      }
      report.detection.push_back({options.illumination, all[t]->name,
                                  EvaluatePlaceDetection(frames, all[t]->place_labels)});
    }
  }
  std::vector<int> sizes;
  for (const Traversal* t : all) sizes.push_back(t->size());
  const LocalisationOptions localisation{tolerance, options.max_fine_place_frames};
  report.max_fine_place_frames = options.max_fine_place_frames;
  report.localisation =
      ScoreLocalisation(report.decisions, sizes, ground_truth, first_revisit, localisation);
  for (int t = first_revisit; t < static_cast<int>(all.size()); ++t) {
    report.localisation_per_revisit.push_back(
        ScoreLocalisation(report.decisions, sizes, ground_truth, first_revisit, localisation, t));
  }
  report.by_method.push_back({options.illumination, options.subplaces, options.tau_r, report.places,
                              report.places_per_revisit, report.counts, report.localisation});
  // Server-side time per frame (decode + descriptor + detection + memory).
  TimingRow timing;
  timing.illumination = absl::StrCat(options.illumination, " (server)");
  timing.frames = static_cast<int>(processing_seconds.size());
  timing.places = static_cast<int>(report.decisions.size());
  if (!processing_seconds.empty()) {
    std::vector<double> sorted = processing_seconds;
    std::sort(sorted.begin(), sorted.end());
    double sum = 0;
    for (double s : sorted) sum += s;
    timing.descriptor_ms_mean = 1e3 * sum / sorted.size();
    timing.descriptor_ms_p50 = 1e3 * sorted[sorted.size() / 2];
  }
  report.timing.push_back(timing);
  return report;
}

}  // namespace topos::bench
