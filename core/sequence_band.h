// BestBand: the SeqSLAM-style alignment (Milford & Wyeth 2012) of a detected
// place's frames, in stream order, with a learned place's frames, in stored
// order — the frame-level sequence evidence the place memory's band rule
// (core/place_memory.h, "The band rule") verifies a place with.
//
// Given the similarity s(i, j) of query frame i (0 .. n − 1) with reference
// frame j (0 .. m − 1), a band of slope v and offset o pairs query frame i
// with reference frame j_i = o + round(v · i); the band's score is the mean
// s(i, j_i) over the query frames whose j_i falls inside [0, m) (the band may
// run off either end: a revisit place rarely starts where the learned place
// did). BestBand returns the band of highest score among the slopes given
// and every offset whose band holds at least `min_inside` query frames inside
// the reference; ties go to the smaller slope index, then the smaller offset.
//
// Why a band and not the best frame per query frame: at night or from the
// side a single frame's best match is right for about half of the frames
// (EVALUATION.md, "Sequence context": R@1 0.45-0.64), but the mean along a
// band of 10-20 frames finds the right frames for 94-99.5 % of them: noise
// in one frame's ρ does not repeat along a diagonal, the true alignment does.
// The slopes cover a revisit at another pace than the learned walk.
//
// Cost: O(|slopes| · (n + m) · n) additions over the n × m similarities.
//
// Thread-safety: pure functions.
#ifndef TOPOS_CORE_SEQUENCE_BAND_H_
#define TOPOS_CORE_SEQUENCE_BAND_H_

#include <limits>
#include <span>

namespace topos {

struct BandAlignment {
  // -inf when no band holds min_inside frames (e.g. m < min_inside).
  double score = -std::numeric_limits<double>::infinity();
  int offset = 0;
  double slope = 1.0;
  int inside = 0;  // query frames whose band position is inside [0, m)
};

// `similarity` is row-major n x m (n, m >= 1); slopes > 0; min_inside >= 1.
// Sizes that do not fit give the -inf alignment.
BandAlignment BestBand(std::span<const double> similarity, int n, int m,
                       std::span<const double> slopes, int min_inside);

}  // namespace topos

#endif  // TOPOS_CORE_SEQUENCE_BAND_H_
