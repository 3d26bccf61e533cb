#include "bench/lib/place_replay.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"

namespace topos::bench {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Keeps one subplace of every frame (the "without subplaces" runs).
void CollapseSubplaces(DetectedPlace* place) {
  Subplace all;
  for (int i = 0; i < static_cast<int>(place->frame_ids.size()); ++i) all.members.push_back(i);
  all.mean = place->mean;
  place->subplaces.assign(1, std::move(all));
}

// True iff at least half of `frames` (of traversal t) have a counterpart
// among `held` (frame ids of learned frames).
bool HalfHaveCounterparts(const CorrespondenceTable& ground_truth, int traversal_count,
                          int tolerance, int t, const std::vector<int>& frames,
                          const std::set<uint64_t>& held) {
  if (frames.empty()) return false;
  int with = 0;
  for (int f : frames) {
    bool found = false;
    for (int u = 0; u < traversal_count && !found; ++u) {
      for (int g : ground_truth.Counterparts(t, f, u, tolerance)) {
        if (held.count(FrameId(u, g))) {
          found = true;
          break;
        }
      }
    }
    with += found ? 1 : 0;
  }
  return 2 * with >= static_cast<int>(frames.size());
}

}  // namespace

uint64_t FrameId(int traversal, int frame) {
  return (static_cast<uint64_t>(traversal) << 32) | static_cast<uint64_t>(frame + 1);
}

std::pair<int, int> FromFrameId(uint64_t id) {
  return {static_cast<int>(id >> 32), static_cast<int>((id & 0xffffffffu) - 1)};
}

PlaceMetrics CountRecognitions(const std::vector<PlaceDecisionRecord>& decisions, int first_revisit,
                               int traversal) {
  PlaceMetrics m;
  for (const PlaceDecisionRecord& d : decisions) {
    if (d.traversal < first_revisit || (traversal >= 0 && d.traversal != traversal)) continue;
    ++m.revisit_places;
    m.with_counterpart += d.has_counterpart ? 1 : 0;
    if (d.recognized) {
      ++m.recognitions;
      (d.correct ? m.true_recognitions : m.false_recognitions)++;
    }
  }
  m.precision = m.recognitions > 0 ? static_cast<double>(m.true_recognitions) / m.recognitions : 0;
  m.recall =
      m.with_counterpart > 0 ? static_cast<double>(m.true_recognitions) / m.with_counterpart : 0;
  return m;
}

TraversalCounts CountTraversal(const std::vector<PlaceDecisionRecord>& decisions, int traversal,
                               const std::string& name, bool learn) {
  TraversalCounts c;
  c.traversal = name;
  c.learn = learn;
  for (const PlaceDecisionRecord& d : decisions) {
    if (d.traversal != traversal) continue;
    ++c.detected;
    c.first_time += (learn || !d.has_counterpart) ? 1 : 0;
    if (!d.recognized) {
      ++c.learned;
    } else {
      (d.correct ? c.true_recognitions : c.false_recognitions)++;
    }
  }
  return c;
}

absl::StatusOr<DetectedTraversal> DetectPlaces(int traversal,
                                               const std::vector<FrameFeatures>& features,
                                               const PlaceDetectorOptions& options) {
  TOPOS_ASSIGN_OR_RETURN(PlaceDetector detector, PlaceDetector::Create(options));
  DetectedTraversal out;
  out.push_seconds.reserve(features.size());
  for (int f = 0; f < static_cast<int>(features.size()); ++f) {
    const auto start = std::chrono::steady_clock::now();
    absl::StatusOr<FrameResult> r = detector.Push(FrameId(traversal, f), features[f]);
    out.push_seconds.push_back(SecondsSince(start));
    if (!r.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("traversal ", traversal, " frame ", f, ": ", r.status().message()));
    }
    if (r->closed_place) out.places.push_back(std::move(*r->closed_place));
  }
  FinishResult finish = detector.Finish();
  if (finish.closed_place) out.places.push_back(std::move(*finish.closed_place));
  return out;
}

absl::StatusOr<ReplayResult> ReplayMemory(const std::vector<DetectedTraversal>& detected,
                                          const std::vector<std::string>& names, int first_revisit,
                                          const PlaceMemoryOptions& options, bool subplaces,
                                          const CorrespondenceTable& ground_truth, int tolerance) {
  const int traversal_count = static_cast<int>(detected.size());
  if (static_cast<int>(names.size()) != traversal_count ||
      ground_truth.traversal_count() != traversal_count) {
    return absl::InvalidArgumentError(
        absl::StrCat("replay: ", traversal_count, " detected traversals but ", names.size(),
                     " names and ", ground_truth.traversal_count(), " ground-truth traversals"));
  }
  TOPOS_ASSIGN_OR_RETURN(PlaceMemory memory, PlaceMemory::Create(options));
  ReplayResult out;
  for (int t = 0; t < traversal_count; ++t) {
    // The place this traversal's robot was in just before (kBestPlace rules
    // 2-3 and the topological links); each traversal is a new stream.
    ObserveContext context;
    for (DetectedPlace place : detected[t].places) {  // a copy: subplaces may be collapsed
      if (!subplaces) CollapseSubplaces(&place);
      PlaceDecisionRecord record;
      record.traversal = t;
      for (uint64_t id : place.frame_ids) record.frames.push_back(FromFrameId(id).second);
      if (t < first_revisit) {
        const auto start = std::chrono::steady_clock::now();
        TOPOS_ASSIGN_OR_RETURN(Decision d, memory.Learn(place, names[t], context));
        out.decision_seconds.push_back(SecondsSince(start));
        context.previous_place_id = d.place_id;
        record.place_id = d.place_id;
        out.decisions.push_back(std::move(record));
        continue;
      }
      // The memory as it was before this place: all held frames, and per place.
      std::set<uint64_t> prior;
      std::map<uint64_t, std::set<uint64_t>> prior_of_place;
      for (const LearnedPlace& p : memory.places()) {
        prior.insert(p.frame_ids.begin(), p.frame_ids.end());
        prior_of_place[p.id].insert(p.frame_ids.begin(), p.frame_ids.end());
      }
      const auto start = std::chrono::steady_clock::now();
      TOPOS_ASSIGN_OR_RETURN(Decision d, memory.Observe(place, names[t], context));
      out.decision_seconds.push_back(SecondsSince(start));
      context.previous_place_id = d.place_id;
      context.path_place_id = d.path_place_id;
      context.path_from_id = d.path_from_id;
      context.path_length = d.path_length;
      record.recognized = d.kind == DecisionKind::kRecognized;
      record.place_id = d.place_id;
      record.score = d.score;
      record.has_counterpart =
          HalfHaveCounterparts(ground_truth, traversal_count, tolerance, t, record.frames, prior);
      if (record.recognized) {
        record.correct = HalfHaveCounterparts(ground_truth, traversal_count, tolerance, t,
                                              record.frames, prior_of_place[d.place_id]);
      }
      // A trace of every revisit decision for diagnosing false merges
      // (docs/evaluation/evidence-checks.md): g, its ρ part, the runner-up, the
      // band (with band_veto or the band rule) and the best place's frames.
      if (std::getenv("TOPOS_DEBUG_DECISIONS") != nullptr) {
        const Recognition& r = d.recognition;
        std::fprintf(stderr,
                     "DBG %s f%d-%d n%zu cp%d rec%d ok%d g%.3f rho%.3f ru%.3f best%llu band%llu "
                     "bs%.3f bru%.3f ev%d\n",
                     names[t].c_str(), record.frames.front(), record.frames.back(),
                     record.frames.size(), record.has_counterpart, record.recognized,
                     record.correct, r.best_score, r.best_correlation, r.runner_up_score,
                     static_cast<unsigned long long>(r.best_place_id),
                     static_cast<unsigned long long>(r.band_place_id), r.band_score,
                     r.band_runner_up_score, r.evidence_declined);
        if (r.best_place_id != 0) {
          const LearnedPlace* bp = memory.place(r.best_place_id);
          const auto [t0, f0] = FromFrameId(bp->frame_ids.front());
          const auto [t1, f1] = FromFrameId(bp->frame_ids.back());
          std::fprintf(stderr, "DBGPLACE %llu t%d f%d - t%d f%d n%zu\n",
                       static_cast<unsigned long long>(r.best_place_id), t0, f0, t1, f1,
                       bp->frame_ids.size());
        }
      }
      out.decisions.push_back(std::move(record));
    }
  }
  out.overall = CountRecognitions(out.decisions, first_revisit);
  out.overall.learned_places = memory.size();
  for (int t = first_revisit; t < traversal_count; ++t) {
    PlaceMetrics m = CountRecognitions(out.decisions, first_revisit, t);
    m.learned_places = memory.size();
    out.per_revisit.push_back(m);
  }
  for (int t = 0; t < traversal_count; ++t) {
    out.counts.push_back(CountTraversal(out.decisions, t, names[t], t < first_revisit));
  }
  return out;
}

void ScoreDecisionsInOrder(const CorrespondenceTable& ground_truth, int first_revisit,
                           int tolerance, std::vector<PlaceDecisionRecord>* records) {
  const int traversal_count = ground_truth.traversal_count();
  std::set<uint64_t> held;
  std::map<uint64_t, std::set<uint64_t>> held_by_place;
  for (PlaceDecisionRecord& r : *records) {
    if (r.traversal >= first_revisit) {
      r.has_counterpart = HalfHaveCounterparts(ground_truth, traversal_count, tolerance,
                                               r.traversal, r.frames, held);
      r.correct =
          r.recognized && HalfHaveCounterparts(ground_truth, traversal_count, tolerance,
                                               r.traversal, r.frames, held_by_place[r.place_id]);
    }
    for (int f : r.frames) {
      held.insert(FrameId(r.traversal, f));
      held_by_place[r.place_id].insert(FrameId(r.traversal, f));
    }
  }
}

}  // namespace topos::bench
