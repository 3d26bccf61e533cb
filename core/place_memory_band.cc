// PlaceMemory's band rule: sequence-verified recognition when kBestPlace's
// rules 1-2 declined (core/place_memory.h, "The band rule", states it; the
// alignment is core/sequence_band.h).
#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <utility>
#include <vector>

#include "core/place_memory.h"
#include "core/place_memory_query.h"
#include "core/sequence_band.h"
#include "core/shifted_correlation.h"

namespace topos {
namespace {

// The bounds that keep the rule's cost per detected place small (header
// comment): the best places by g whose bands are compared, all places
// compared at most, and the frames each side contributes.
constexpr int kBandTopPlaces = 3;
constexpr int kBandMaxPlaces = 8;
constexpr int kBandMaxQueryFrames = 32;
constexpr int kBandMaxReferenceFrames = 64;
// A revisit at 0.8x to 1.25x the learned walk's pace (frames per frame).
constexpr double kBandSlopes[] = {0.8, 1.0, 1.25};

}  // namespace

int PlaceMemory::BestBandPlace(const Query& query, std::vector<std::pair<double, int>> scored,
                               int previous_leaf, Recognition* out) const {
  std::sort(scored.begin(), scored.end(), [](const auto& a, const auto& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  });
  // The places compared: the best by g, the place the robot just left (a
  // competitor only, rule 3), then the best places' neighbours.
  std::vector<int> leaves;
  auto add = [&](int leaf) {
    if (static_cast<int>(leaves.size()) >= kBandMaxPlaces) return;
    if (std::find(leaves.begin(), leaves.end(), leaf) == leaves.end()) leaves.push_back(leaf);
  };
  const int top = std::min<int>(kBandTopPlaces, static_cast<int>(scored.size()));
  for (int k = 0; k < top; ++k) add(scored[k].second);
  if (previous_leaf >= 0) add(previous_leaf);
  for (int k = 0; k < top; ++k) {
    for (uint64_t n : places_[scored[k].second].neighbours) add(places_[n - 1].leaf);
  }
  if (leaves.empty()) return -1;

  // Query frames in stream order; a long place is subsampled with a stride,
  // which scales the slopes.
  const std::vector<std::vector<float>>& frames = query.place->descriptors;
  const int stride = std::max(
      1, (static_cast<int>(frames.size()) + kBandMaxQueryFrames - 1) / kBandMaxQueryFrames);
  std::vector<int> rows;
  for (int i = 0; i < static_cast<int>(frames.size()); i += stride) rows.push_back(i);
  const int n = static_cast<int>(rows.size());
  if (n == 0) return -1;
  std::vector<double> slopes;
  for (double v : kBandSlopes) slopes.push_back(v * stride);
  const int min_inside =
      std::clamp(static_cast<int>(std::ceil(options_.band_fraction * n - 1e-9)), 1, n);
  const int column_length =
      options_.max_column_shift > 0 ? options_.view_column_length : options_.descriptor_length;
  const int dimension = options_.descriptor_length;

  constexpr double kNone = -std::numeric_limits<double>::infinity();
  int winner = -1;
  double winner_score = kNone;
  std::vector<double> scores(leaves.size(), kNone);
  std::vector<std::span<const float>> query_views;
  for (int i : rows) query_views.emplace_back(frames[i]);
  for (size_t c = 0; c < leaves.size(); ++c) {
    const LearnedPlace& p = places_[leaves[c]];
    const int m = std::min(p.frame_count(), kBandMaxReferenceFrames);
    if (m == 0) continue;
    std::vector<std::span<const float>> stored;
    for (int j = 0; j < m; ++j) {
      stored.emplace_back(p.descriptors.data() + static_cast<size_t>(j) * dimension, dimension);
    }
    const std::vector<double> similarity =
        ShiftedCorrelationMatrix(query_views, stored, column_length, options_.max_column_shift);
    // A competitor shorter than the majority competes with all its frames;
    // the winner must hold the majority.
    const BandAlignment held = BestBand(similarity, n, m, slopes, min_inside);
    const BandAlignment any = m >= min_inside ? held : BestBand(similarity, n, m, slopes, m);
    scores[c] = any.score;
    if (leaves[c] != previous_leaf && held.score > winner_score) {
      winner_score = held.score;
      winner = static_cast<int>(c);
    }
  }
  if (winner < 0) return -1;
  double runner_up = kNone;
  for (size_t c = 0; c < leaves.size(); ++c) {
    if (static_cast<int>(c) != winner) runner_up = std::max(runner_up, scores[c]);
  }
  out->band_place_id = places_[leaves[winner]].id;
  out->band_score = winner_score;
  out->band_runner_up_score = runner_up;
  return leaves[winner];
}

void PlaceMemory::BandRule(const Query& query, std::vector<std::pair<double, int>> scored,
                           int previous_leaf, Recognition* out) const {
  const int winner = BestBandPlace(query, std::move(scored), previous_leaf, out);
  if (winner < 0 || !(out->band_score > options_.band_threshold) ||
      !(out->band_score - out->band_runner_up_score >= options_.band_margin)) {
    return;
  }
  FinishAtLeaf(query, winner, out);
  out->by_band = true;
}

}  // namespace topos
