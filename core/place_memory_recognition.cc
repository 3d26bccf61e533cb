// PlaceMemory's scores (g, f, η, ρ) and the thesis's recognition: the walk
// from the root and, for large memories, the candidate search
// (core/place_memory.h states the rules).
// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include <algorithm>
#include <optional>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "core/place_memory.h"
#include "core/place_memory_query.h"
#include "core/shifted_correlation.h"

namespace topos {

Eigen::MatrixXd PlaceMemory::GatherScaled(const std::vector<FrameRef>& refs) const {
  const int d = options_.descriptor_length;
  const double scale = 1.0 / (scale_high_ - scale_low_);
  Eigen::MatrixXd out(d, static_cast<Eigen::Index>(refs.size()));
  for (size_t c = 0; c < refs.size(); ++c) {
    const std::span<const float> x = Frame(refs[c]);
    for (int i = 0; i < d; ++i) out(i, static_cast<Eigen::Index>(c)) = (x[i] - scale_low_) * scale;
  }
  return out;
}

// η for every query subplace: fraction of its frames with f(x) > 0.
static std::vector<double> AcceptedFractions(const Eigen::VectorXd& values,
                                             const std::vector<int>& offsets,
                                             const std::vector<int>& sizes) {
  std::vector<double> eta(offsets.size(), 0.0);
  for (size_t j = 0; j < offsets.size(); ++j) {
    int accepted = 0;
    for (int c = 0; c < sizes[j]; ++c) accepted += values[offsets[j] + c] > 0.0 ? 1 : 0;
    eta[j] = static_cast<double>(accepted) / sizes[j];
  }
  return eta;
}

double PlaceMemory::AcceptedFraction(const FrameSvm& model, const Query& query,
                                     int query_subplace) const {
  if (model.support.empty()) return 0.0;
  const Query::Sub& sub = query.subs[query_subplace];
  OneClassSvmModel m;
  m.coefficients = model.coefficients;
  m.rho = model.rho;
  const Eigen::VectorXd values = OneClassDecisionValues(
      m, options_.svm.gamma, GatherScaled(model.support),
      query.scaled.middleCols(sub.offset, static_cast<Eigen::Index>(sub.members.size())));
  return AcceptedFractions(values, {0}, {static_cast<int>(sub.members.size())})[0];
}

double PlaceMemory::ViewCorrelation(const Query& query, int query_subplace,
                                    std::span<const float> mean, std::span<const double> z) const {
  if (options_.max_column_shift > 0) {
    return ShiftedCorrelation(query.subs[query_subplace].mean, mean, options_.view_column_length,
                              options_.max_column_shift);
  }
  return CorrelationOfStandardized(query.subs[query_subplace].z, z);
}

double PlaceMemory::SubplaceScore(const Query& query, int query_subplace,
                                  std::span<const float> mean, const std::vector<double>& z,
                                  const FrameSvm& model) const {
  return ViewCorrelation(query, query_subplace, mean, z) +
         AcceptedFraction(model, query, query_subplace);
}

double PlaceMemory::NodeScore(const Query& query, TreeNode node) const {
  const ScoreParts parts = NodeScoreParts(query, node);
  return parts.correlation + parts.votes;
}

PlaceMemory::ScoreParts PlaceMemory::NodeScoreParts(const Query& query, TreeNode node) const {
  const std::span<const float> mean = NodeMean(node);
  const std::vector<double> z =
      options_.max_column_shift > 0 ? std::vector<double>() : StandardizeForCorrelation(mean);
  const FrameSvm& model = node.is_leaf ? places_[node.index].model : nodes_[node.index].model;
  std::vector<double> eta(query.subs.size(), 0.0);
  if (!model.support.empty()) {
    OneClassSvmModel m;
    m.coefficients = model.coefficients;
    m.rho = model.rho;
    // One evaluation over every query frame at once.
    const Eigen::VectorXd values =
        OneClassDecisionValues(m, options_.svm.gamma, GatherScaled(model.support), query.scaled);
    std::vector<int> offsets, sizes;
    for (const Query::Sub& s : query.subs) {
      offsets.push_back(s.offset);
      sizes.push_back(static_cast<int>(s.members.size()));
    }
    eta = AcceptedFractions(values, offsets, sizes);
  }
  ScoreParts parts;
  for (size_t j = 0; j < query.subs.size(); ++j) {
    parts.correlation += query.subs[j].weight * ViewCorrelation(query, static_cast<int>(j), mean, z);
    parts.votes += query.subs[j].weight * eta[j];
  }
  return parts;
}

void PlaceMemory::FinishAtLeaf(const Query& query, int leaf, Recognition* out) const {
  const LearnedPlace& p = places_[leaf];
  int best = 0;
  double best_score = -1e300;
  for (size_t l = 0; l < p.subplaces.size(); ++l) {
    const std::vector<double> z = StandardizeForCorrelation(p.subplaces[l].mean);
    double f = 0.0;
    for (size_t j = 0; j < query.subs.size(); ++j) {
      f += query.subs[j].weight * SubplaceScore(query, static_cast<int>(j), p.subplaces[l].mean, z,
                                                p.subplaces[l].model);
    }
    if (f > best_score) {
      best_score = f;
      best = static_cast<int>(l);
    }
  }
  out->recognized = true;
  out->place_id = p.id;
  out->subplace = best;
  out->score = best_score;
}

Recognition PlaceMemory::WalkFromRoot(const Query& query) const {
  Recognition out;
  TreeNode current = tree_.root();
  if (current.is_leaf) {
    const double g = NodeScore(query, current);
    out.path.push_back({current, g});
    out.score = g;
    if (g <= options_.recognition_threshold) return out;
  }
  while (!current.is_leaf) {
    const auto [left, right] = tree_.Children(current.index);
    const double g_left = NodeScore(query, left);
    const double g_right = NodeScore(query, right);
    out.stale_model = out.stale_model || IsStale(left) || IsStale(right);
    const bool take_left = g_left >= g_right;
    const TreeNode chosen = take_left ? left : right;
    const double g = take_left ? g_left : g_right;
    out.path.push_back({chosen, g});
    out.score = g;
    if (g <= options_.recognition_threshold) return out;
    current = chosen;
  }
  FinishAtLeaf(query, current.index, &out);
  return out;
}

std::vector<int> PlaceMemory::CandidateLeaves(const Query& query) const {
  std::vector<std::vector<double>> zs;
  std::vector<double> weights;
  for (const Query::Sub& s : query.subs) {
    zs.push_back(s.z);
    weights.push_back(s.weight);
  }
  return index_.Nearest(zs, weights, options_.candidate_count);
}

Recognition PlaceMemory::SearchCandidates(const Query& query) const {
  Recognition out;
  out.used_candidate_search = true;
  std::vector<int> candidates = CandidateLeaves(query);
  // Exact re-ranking by Σ_j w_j ρ.
  std::vector<std::pair<double, int>> ranked;
  for (int leaf : candidates) {
    const std::vector<double> z = StandardizeForCorrelation(places_[leaf].mean);
    double r = 0.0;
    for (size_t j = 0; j < query.subs.size(); ++j) {
      r += query.subs[j].weight * ViewCorrelation(query, static_cast<int>(j), places_[leaf].mean, z);
    }
    ranked.push_back({r, leaf});
  }
  std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  });
  if (static_cast<int>(ranked.size()) > options_.verified_candidates) {
    ranked.resize(options_.verified_candidates);
  }
  int winner = -1;
  double winner_score = -1e300;
  std::vector<RecognitionStep> winner_steps;
  double best_failed = -1e300;
  std::vector<RecognitionStep> best_failed_steps;
  bool stale_model = false;
  for (const auto& [unused, leaf] : ranked) {
    std::vector<RecognitionStep> steps;
    TreeNode node = TreeNode::Leaf(leaf);
    double g = NodeScore(query, node);
    const double leaf_score = g;
    bool confirmed = true;
    for (int level = 0;; ++level) {
      steps.push_back({node, g});
      if (g <= options_.recognition_threshold) {
        confirmed = false;
        break;
      }
      if (level == options_.confirm_levels) break;
      const std::optional<int> parent = tree_.Parent(node);
      if (!parent.has_value()) break;
      const auto [left, right] = tree_.Children(*parent);
      const bool is_left = left == node;
      const double g_sibling = NodeScore(query, is_left ? right : left);
      stale_model = stale_model || IsStale(left) || IsStale(right);
      // The walk takes the left child on ties.
      if (is_left ? g < g_sibling : g <= g_sibling) {
        confirmed = false;
        break;
      }
      node = TreeNode::Internal(*parent);
      g = NodeScore(query, node);
      stale_model = stale_model || IsStale(node);
    }
    std::reverse(steps.begin(), steps.end());
    if (confirmed && leaf_score > winner_score) {
      winner = leaf;
      winner_score = leaf_score;
      winner_steps = std::move(steps);
    } else if (!confirmed && leaf_score > best_failed) {
      best_failed = leaf_score;
      best_failed_steps = std::move(steps);
    }
  }
  out.stale_model = stale_model;
  if (winner < 0) {
    out.path = std::move(best_failed_steps);
    out.score = ranked.empty() ? 0.0 : best_failed;
    return out;
  }
  out.path = std::move(winner_steps);
  FinishAtLeaf(query, winner, &out);
  return out;
}

Recognition PlaceMemory::RecognizeQuery(const Query& query, const ObserveContext& context) const {
  if (size() == 0 || size() < options_.min_places_for_recognition) return Recognition{};
  if (options_.rule == RecognitionRule::kBestPlace) return BestPlace(query, context);
  Recognition out = size() <= options_.exact_walk_max_places ? WalkFromRoot(query)
                                                             : SearchCandidates(query);
  if (out.stale_model && out.recognized) {
    // Bounded retraining, rule 4: a model this decision read may not be the
    // one of its node's members, so nothing is recognised.
    out.recognized = false;
    out.place_id = 0;
    out.subplace = -1;
    out.score = out.path.empty() ? 0.0 : out.path.back().score;
  }
  return out;
}

}  // namespace topos
