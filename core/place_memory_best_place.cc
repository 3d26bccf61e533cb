// PlaceMemory's kBestPlace recognition rule and the topological links
// (core/place_memory.h states the rules).
//
// Evidence checks (PlaceMemoryOptions::min_own_place_svm_votes, off in the
// struct and 0.01 in the map defaults; band_veto, off). A place rules 1-2
// accept is still declined (learned: a duplicate, never a merge) when
//   * b is a place the observing robot itself contributed to (Observe's
//     robot_id; Recognize has none) and its SVM's vote Σ_j w_j η_j is below
//     min_own_place_svm_votes: g = ρ + η, and a g just above τ_r from ρ
//     alone means no frame of D falls inside b's learned distribution. The
//     robot's own earlier places share its light, so ρ alone aliases: every
//     false merge of the map defaults across a sideways shift plus a change
//     of light that was traced was a place the same walk had learned
//     20-100 frames before, at g = ρ 0.953-0.959 with η = 0
//     (docs/evaluation/evidence-checks.md). A floor on every place would
//     cost the true recognitions across a viewpoint shift, whose η is often
//     0 too;
//   * with band_veto, the best band (the band rule's alignment, the same
//     compared places and band_fraction) lies in another place than b: the
//     place mean matched, the frames in their order did not.
// With the band rule on, a declined place then goes to the band rule.
#include <algorithm>
#include <limits>
#include <numeric>
#include <utility>
#include <vector>

#include "core/place_memory.h"
#include "core/place_memory_query.h"
#include "core/shifted_correlation.h"

namespace topos {

Recognition PlaceMemory::BestPlace(const Query& query, const ObserveContext& context) const {
  std::vector<int> candidates;
  if (size() <= options_.exact_walk_max_places) {
    candidates.resize(size());
    std::iota(candidates.begin(), candidates.end(), 0);
  } else {
    candidates = CandidateLeaves(query);
    // The path rule's places join the candidates (a bounded few).
    if (options_.path_rule() && context.path_place_id != 0) {
      for (int leaf : LeavesWithinLinks(context.path_place_id, options_.sequence_hops)) {
        if (std::find(candidates.begin(), candidates.end(), leaf) == candidates.end()) {
          candidates.push_back(leaf);
        }
      }
    }
  }
  // Rule 3: the place the stream just left is not a candidate.
  const int previous_leaf =
      context.previous_place_id != 0 ? place(context.previous_place_id)->leaf : -1;
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  int best = -1;
  double best_score = kNone;
  double runner_up = kNone;
  double best_correlation = 0.0;
  std::vector<std::pair<double, int>> scored;  // (g, leaf), for the band rule
  for (int leaf : candidates) {
    if (leaf == previous_leaf) continue;
    const ScoreParts parts = NodeScoreParts(query, TreeNode::Leaf(leaf));
    const double g = parts.correlation + parts.votes;
    scored.emplace_back(g, leaf);
    if (g > best_score || (g == best_score && leaf < best)) {
      runner_up = best_score;
      best_score = g;
      best = leaf;
      best_correlation = parts.correlation;
    } else if (g > runner_up) {
      runner_up = g;
    }
  }
  Recognition out;
  if (best < 0) return out;
  out.best_place_id = places_[best].id;
  out.best_score = best_score;
  out.runner_up_score = runner_up;
  out.best_correlation = best_correlation;
  out.path.push_back({TreeNode::Leaf(best), best_score});
  out.score = best_score;
  // Rule 2: the margin, relaxed along the robot's path.
  double margin = options_.recognition_margin;
  if (previous_leaf >= 0 && WithinLinks(context.previous_place_id, places_[best].id,
                                         options_.sequence_hops)) {
    margin = options_.sequence_margin;
  }
  // The path rule: b continues the path the previous place's best started.
  double threshold = options_.recognition_threshold;
  const uint64_t path = options_.path_rule() ? context.path_place_id : 0;
  const uint64_t b = places_[best].id;
  if (path != 0 && b != path && b != context.path_from_id &&
      WithinLinks(path, b, options_.sequence_hops)) {
    out.on_path = true;
    // A path place alone is a path of one.
    if (std::max(context.path_length, 1) >= options_.path_length &&
        (options_.path_vote_fraction <= 0.0 || best_score > options_.recognition_threshold ||
         FrameVoteFraction(query, best) >= options_.path_vote_fraction)) {
      out.path_relaxed = true;
      threshold = options_.path_threshold;
      margin = options_.sequence_margin;
    }
  }
  // Rule 1 and rule 2, then the evidence checks: b's SVM must accept some of
  // D's frames, and D's frames must line up best with b's. The band rule
  // when they decline.
  bool accept = best_score > threshold && best_score - runner_up >= margin;
  const std::vector<std::string>& contributors = places_[best].robot_ids;
  if (accept && best_score - best_correlation < options_.min_own_place_svm_votes &&
      !query.robot_id.empty() &&
      std::find(contributors.begin(), contributors.end(), query.robot_id) != contributors.end()) {
    accept = false;
    out.evidence_declined = true;
  }
  if (accept && options_.band_veto && BestBandPlace(query, scored, previous_leaf, &out) != best) {
    accept = false;
    out.evidence_declined = true;
  }
  if (!accept) {
    if (options_.band_rule()) BandRule(query, std::move(scored), previous_leaf, &out);
    return out;
  }
  FinishAtLeaf(query, best, &out);
  return out;
}

bool PlaceMemory::WithinLinks(uint64_t from, uint64_t to, int hops) const {
  std::vector<uint64_t> frontier = {from};
  std::vector<uint64_t> seen = {from};
  for (int h = 0; h < hops && !frontier.empty(); ++h) {
    std::vector<uint64_t> next;
    for (uint64_t id : frontier) {
      for (uint64_t n : places_[id - 1].neighbours) {
        if (n == to) return true;
        if (std::find(seen.begin(), seen.end(), n) != seen.end()) continue;
        seen.push_back(n);
        next.push_back(n);
      }
    }
    frontier = std::move(next);
  }
  return false;
}

double PlaceMemory::FrameVoteFraction(const Query& query, int leaf) const {
  std::vector<int> leaves = {leaf};
  for (uint64_t n : places_[leaf].neighbours) leaves.push_back(places_[n - 1].leaf);
  const int column_length =
      options_.max_column_shift > 0 ? options_.view_column_length : options_.descriptor_length;
  const std::vector<std::vector<float>>& frames = query.place->descriptors;
  int votes = 0;
  for (const std::vector<float>& x : frames) {
    double best = -std::numeric_limits<double>::infinity();
    int best_leaf = -1;
    for (int l : leaves) {
      for (FrameRef ref : leaf_samples_[l]) {
        const double r = ShiftedCorrelation(x, Frame(ref), column_length, options_.max_column_shift);
        if (r > best) {
          best = r;
          best_leaf = l;
        }
      }
    }
    if (best_leaf == leaf) ++votes;
  }
  return frames.empty() ? 0.0 : static_cast<double>(votes) / static_cast<double>(frames.size());
}

std::vector<int> PlaceMemory::LeavesWithinLinks(uint64_t from, int hops) const {
  std::vector<uint64_t> frontier = {from};
  std::vector<uint64_t> seen = {from};
  std::vector<int> leaves;
  for (int h = 0; h < hops && !frontier.empty(); ++h) {
    std::vector<uint64_t> next;
    for (uint64_t id : frontier) {
      for (uint64_t n : places_[id - 1].neighbours) {
        if (std::find(seen.begin(), seen.end(), n) != seen.end()) continue;
        seen.push_back(n);
        next.push_back(n);
        leaves.push_back(places_[n - 1].leaf);
      }
    }
    frontier = std::move(next);
  }
  return leaves;
}

void PlaceMemory::Link(uint64_t a, uint64_t b, std::vector<uint64_t>* changed) {
  if (a == 0 || b == 0 || a == b) return;
  auto add = [&](uint64_t from, uint64_t to) {
    std::vector<uint64_t>& links = places_[from - 1].neighbours;
    auto it = std::lower_bound(links.begin(), links.end(), to);
    if (it != links.end() && *it == to) return;
    links.insert(it, to);
    if (std::find(changed->begin(), changed->end(), from) == changed->end()) {
      changed->push_back(from);
    }
  };
  add(a, b);
  add(b, a);
}

}  // namespace topos
