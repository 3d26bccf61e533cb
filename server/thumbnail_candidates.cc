#include "server/thumbnail_candidates.h"

#include <algorithm>
#include <limits>

namespace topos::server {

void ThumbnailCandidates::Offer(uint64_t sequence_number, const std::string& encoded) {
  if (offers_++ % stride_ != 0) return;
  kept_.push_back({sequence_number, encoded});
  if (kept_.size() <= static_cast<size_t>(kMaxCandidates)) return;
  // Keep offers 0, 2s, 4s, ... of the sample: the new stride's multiples.
  size_t out = 0;
  for (size_t i = 0; i < kept_.size(); i += 2, ++out) {
    if (out != i) kept_[out] = std::move(kept_[i]);  // never self-move: it empties a string
  }
  kept_.resize(out);
  stride_ *= 2;
}

const ThumbnailCandidates::Candidate* ThumbnailCandidates::Choose(
    const DetectedPlace& place) const {
  const Candidate* best = nullptr;
  double best_distance = std::numeric_limits<double>::infinity();
  for (const Candidate& candidate : kept_) {
    auto it = std::find(place.frame_ids.begin(), place.frame_ids.end(), candidate.sequence_number);
    if (it == place.frame_ids.end()) continue;
    const std::vector<float>& descriptor = place.descriptors[it - place.frame_ids.begin()];
    double distance = 0.0;
    for (size_t k = 0; k < descriptor.size() && k < place.mean.size(); ++k) {
      const double d = static_cast<double>(descriptor[k]) - place.mean[k];
      distance += d * d;
    }
    if (distance < best_distance) {
      best_distance = distance;
      best = &candidate;
    }
  }
  return best;
}

void ThumbnailCandidates::DropThrough(uint64_t sequence_number) {
  kept_.erase(
      std::remove_if(kept_.begin(), kept_.end(),
                     [&](const Candidate& c) { return c.sequence_number <= sequence_number; }),
      kept_.end());
  offers_ = kept_.size();
  stride_ = 1;
}

void ThumbnailCandidates::DropAfter(uint64_t sequence_number) {
  kept_.erase(
      std::remove_if(kept_.begin(), kept_.end(),
                     [&](const Candidate& c) { return c.sequence_number > sequence_number; }),
      kept_.end());
}

int64_t ThumbnailCandidates::bytes() const {
  int64_t total = 0;
  for (const Candidate& c : kept_) total += static_cast<int64_t>(c.encoded.size());
  return total;
}

}  // namespace topos::server
