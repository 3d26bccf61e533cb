#include "core/sequence_band.h"

#include <cmath>
#include <cstddef>

namespace topos {

BandAlignment BestBand(std::span<const double> similarity, int n, int m,
                       std::span<const double> slopes, int min_inside) {
  BandAlignment best;
  if (n < 1 || m < 1 || min_inside < 1 || min_inside > n ||
      similarity.size() != static_cast<size_t>(n) * static_cast<size_t>(m)) {
    return best;
  }
  for (double slope : slopes) {
    if (!(slope > 0.0)) continue;
    // Band position of query frame i relative to the offset.
    const int last = static_cast<int>(std::lround(slope * (n - 1)));
    for (int offset = -last; offset < m; ++offset) {
      double sum = 0.0;
      int inside = 0;
      for (int i = 0; i < n; ++i) {
        const int j = offset + static_cast<int>(std::lround(slope * i));
        if (j < 0 || j >= m) continue;
        sum += similarity[static_cast<size_t>(i) * m + j];
        ++inside;
      }
      if (inside < min_inside) continue;
      const double score = sum / inside;
      if (score > best.score) {
        best.score = score;
        best.offset = offset;
        best.slope = slope;
        best.inside = inside;
      }
    }
  }
  return best;
}

}  // namespace topos
