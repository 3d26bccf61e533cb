// ShiftedCorrelation: the Pearson correlation of two place views, maximised
// over small sideways displacements of one view against the other (a Topos
// extension of the thesis's ρ, eq. 3.10).
//
// Why: the gradient block (core/gradient_block.h) is a rigid grid of HOG
// blocks over the whole field of view, so a robot walking a metre to the
// side of the first one sees every structure one block column further left
// or right, and the rigid ρ of the two views drops to that of unrelated
// places. Comparing the views also at ±1 column (±12.5 % of the width,
// ±11° of a 90° lens) restores it: on the validation pairs of EVALUATION.md
// ("Place view") frame Recall@1 under a sideways shift rose from 0.38-0.72
// to 0.73-0.85 with no loss on unshifted pairs.
//
// Layout: the view is `columns` columns of `column_length` consecutive values
// each (column-major: cv::HOGDescriptor stores its blocks column by column,
// so a column of the 7 x 3-block gradient block is 3 x 36 = 108 consecutive
// values). A shift by s columns pairs column c of `a` with column c - s of
// `b`; only the overlapping columns take part, so each shifted overlap is one
// contiguous range of each vector.
//
//   ρ_S(a, b) = max over s in [-S, S] of ρ(a[overlap(s)], b[overlap(-s)])
//
// with ρ the Pearson correlation; ρ_0 is exactly ρ. A constant overlap has
// correlation 0.
//
// Thread-safety: a pure function.
#ifndef TOPOS_CORE_SHIFTED_CORRELATION_H_
#define TOPOS_CORE_SHIFTED_CORRELATION_H_

#include <span>
#include <vector>

namespace topos {

// a and b have equal lengths, a multiple of column_length (> 0), and
// max_shift columns (>= 0) leave at least one column of overlap; all three
// are CHECK-ed (programming errors: callers validate their options).
double ShiftedCorrelation(std::span<const float> a, std::span<const float> b, int column_length,
                          int max_shift);

// ρ_S of every view of `a` with every view of `b`, row-major |a| x |b|:
// out[i * |b| + j] equals ShiftedCorrelation(a[i], b[j], ...) up to
// rounding. Each view's overlaps are standardised once, so a pair costs
// 2 max_shift + 1 dot products (matrix products) instead of as many
// two-pass correlations: for the band rule's ~15 x 100 pairs per place.
// Same requirements (CHECK-ed) on every view.
std::vector<double> ShiftedCorrelationMatrix(const std::vector<std::span<const float>>& a,
                                             const std::vector<std::span<const float>>& b,
                                             int column_length, int max_shift);

}  // namespace topos

#endif  // TOPOS_CORE_SHIFTED_CORRELATION_H_
