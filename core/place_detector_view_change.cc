// PlaceDetector's kViewChange segmentation (rules V2-V4 of
// core/place_detector.h) and the stream mean.
#include <algorithm>
#include <utility>
#include <vector>

#include "core/place_detector.h"
#include "core/shifted_correlation.h"

namespace topos {
namespace {

// Mean of views[begin, end).
std::vector<float> MeanView(const std::vector<std::vector<float>>& views, size_t begin,
                            size_t end) {
  std::vector<double> sum(views[begin].size(), 0.0);
  for (size_t f = begin; f < end; ++f) {
    for (size_t i = 0; i < sum.size(); ++i) sum[i] += views[f][i];
  }
  std::vector<float> mean(sum.size());
  const double inv = 1.0 / static_cast<double>(end - begin);
  for (size_t i = 0; i < sum.size(); ++i) mean[i] = static_cast<float>(sum[i] * inv);
  return mean;
}

}  // namespace

void PlaceDetector::AddToStreamMean(std::span<const float> view) {
  if (options_.stream_mean_prior_frames == 0) return;
  if (view_sum_.empty()) view_sum_.assign(view.size(), 0.0);
  for (size_t i = 0; i < view.size(); ++i) view_sum_[i] += view[i];
  ++view_count_;
}

void PlaceDetector::PushViewChange(HeldFrame frame, FrameResult* result) {
  const uint64_t w = static_cast<uint64_t>(options_.change_window);
  waiting_.push_back(std::move(frame));
  const uint64_t p = next_decision_ + waiting_.size() - 1;
  if (p + 1 < 2 * w) return;  // rule V3: no frame can be decided yet
  // waiting_ holds positions p - 2W + 1 .. p: the two windows of c(p - W + 1).
  {
    std::vector<std::vector<float>> views;
    views.reserve(waiting_.size());
    for (const HeldFrame& f : waiting_) views.push_back(f.descriptor);
    std::vector<float> before = MeanView(views, 0, w);
    std::vector<float> after = MeanView(views, w, 2 * w);
    if (options_.stream_mean_prior_frames > 0) {
      // Compared as emitted: minus the stream mean.
      const double count = static_cast<double>(view_count_ + options_.stream_mean_prior_frames);
      for (size_t i = 0; i < before.size(); ++i) {
        const float m = static_cast<float>(view_sum_[i] / count);
        before[i] -= m;
        after[i] -= m;
      }
    }
    const int n = static_cast<int>(before.size());
    const double c = 1.0 - ShiftedCorrelation(before, after, n, 0);
    if (changes_.empty()) change_first_ = p - w + 1;
    changes_.push_back(c);
    result->view_change = c;
  }
  // Rule V4 for t = p - 2W + 1, the oldest waiting frame.
  const uint64_t t = next_decision_;
  auto change_at = [&](uint64_t u) { return changes_[u - change_first_]; };
  bool cut = t >= change_first_ && change_at(t) > options_.change_threshold &&
             place_.size() >= static_cast<size_t>(options_.min_place_frames);
  if (cut) {
    const double ct = change_at(t);
    const uint64_t lo = std::max(change_first_, t >= w ? t - w : 0);
    for (uint64_t u = lo; u <= t + w && cut; ++u) {
      if (u < t && change_at(u) >= ct) cut = false;
      if (u > t && change_at(u) > ct) cut = false;
    }
  }
  if (cut) {
    result->window_close = WindowClose::kValid;
    ++valid_windows_;
    ClosePlace(&result->closed_place, &result->discarded_place_frames);
  }
  AppendToPlace(std::move(waiting_.front()));
  waiting_.erase(waiting_.begin());
  ++next_decision_;
  // The next decision reads c on [next_decision_ - W, next_decision_ + W].
  const uint64_t keep_from = next_decision_ >= w ? next_decision_ - w : 0;
  if (keep_from > change_first_) {
    const uint64_t drop = std::min<uint64_t>(keep_from - change_first_, changes_.size());
    changes_.erase(changes_.begin(), changes_.begin() + static_cast<std::ptrdiff_t>(drop));
    change_first_ += drop;
  }
}

void PlaceDetector::FlushViewChange(std::optional<DetectedPlace>* closed, int* discarded) {
  for (HeldFrame& frame : waiting_) AppendToPlace(std::move(frame));
  waiting_.clear();
  ClosePlace(closed, discarded);
  next_decision_ = 0;
  change_first_ = 0;
  changes_.clear();
}

}  // namespace topos
