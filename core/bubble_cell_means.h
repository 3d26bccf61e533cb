// Per-cell means of the bubble surfaces: the reduced bubble of each channel
// (the original ROS code's "reduceBubble"), computed at cell resolution.
//
// The filter bubbles need the mean, over every pan/tilt cell, of each
// filter's normalised response. The literal route filters the whole image
// five times (five 29 x 29 correlations, ~1.3 G multiply-adds at 640 x 480)
// and then averages. Because the response is linear and the normalisation
// affine, the cell mean of the normalised response is the normalised cell
// mean of the response, and the sum of (k correlated with I) over a rectangle
// C is sum_o k(o) * BoxSum(C shifted by o). With the 2-D integral image S of
// the padded image, BoxSum is four lookups, and since the cells tile the
// frame on a grid of row boundaries R_t and column boundaries C_p,
//   CellSum(t, p) = G(t+1, p+1) - G(t, p+1) - G(t+1, p) + G(t, p),
//   G(t, p)       = sum_{a, b} k(a, b) S(R_t + s + a, C_p + s + b),
// i.e. the kernel correlated with S, sampled only at the ~56 x 70 grid
// corners. The kernels are even in both axes (core/filter_bank.h), so the
// four quadrants of S fold together first: 15 x 15 weights instead of
// 29 x 29, and one (corners x 225) x (225 x 5) product for all five filters,
// ~4.4 M multiply-adds in all. Borders equal BORDER_REFLECT_101 because the
// image is padded with cv::copyMakeBorder first. Everything is in double:
// S reaches ~3e5, and double keeps the result far inside 1e-4 relative of
// the literal route (tests/core/bubble_descriptor_test.cc proves the two equal).
//
// Thread-safe; each calling thread keeps its scratch buffers (the padded
// image and its integral image) between calls.
#ifndef TOPOS_CORE_BUBBLE_CELL_MEANS_H_
#define TOPOS_CORE_BUBBLE_CELL_MEANS_H_

#include <vector>

#include "Eigen/Core"
#include "core/filter_bank.h"
#include "core/pan_tilt_table.h"
#include "opencv2/core.hpp"

namespace topos {

// For each filter of `bank`, the n_pan x n_tilt matrix of cell means of its
// normalised response to `grey` (CV_32FC1, values in [0, 1], the table's
// size). Results are in [0, 1] up to rounding.
std::vector<Eigen::MatrixXd> FilterCellMeans(const cv::Mat& grey, const FilterBank& bank,
                                             const PanTiltTable& table);

}  // namespace topos

#endif  // TOPOS_CORE_BUBBLE_CELL_MEANS_H_
