// The double-Fourier step of the bubble descriptor (thesis appendix A, with
// the original ROS code's constants): from a reduced bubble surface (one value per
// integer-degree pan/tilt cell) to its 10 x 10 pan-rotation invariants.
//
// For every cell (pan p, tilt t) with value v, rho = v + 1 (RHO_0 = 1), and
// for h1, h2 in 0..9 (angles in radians of the integer degrees):
//   a[h1][h2] = sum 4 rho cos(h1 p) cos(h2 t)    b = ... sin(h1 p) cos(h2 t)
//   c[h1][h2] = sum 4 rho cos(h1 p) sin(h2 t)    d = ... sin(h1 p) sin(h2 t)
//   I[h1][h2] = a^2 + b^2 + c^2 + d^2
// and the stored value is log1p(I): the natural log (as the original since
// 2018-06), shifted by one so that I = 0 cannot give -inf and every value is
// >= 0, which the chi-square tests downstream need. The factor 4, the +1 and
// the natural log are the original's, kept so that its thresholds transfer.
//
// A rotation of the robot by k degrees in pan shifts p by k: it rotates each
// pair (a, b) and (c, d) by h1 k, so I is unchanged.
//
// The sums are evaluated as small matrix products with precomputed cos/sin
// tables (HarmonicBasis), in double: no trigonometry per frame.
//
// Pure functions; thread-safe.
#ifndef TOPOS_CORE_BUBBLE_INVARIANTS_H_
#define TOPOS_CORE_BUBBLE_INVARIANTS_H_

#include "Eigen/Core"
#include "core/pan_tilt_table.h"

namespace topos {

// `cell_values` is n_pan x n_tilt (rows follow basis.pan_*'s columns, columns
// basis.tilt_*'s rows). Writes kPanTiltHarmonics^2 floats to `out`, index
// 10 * h1 + h2.
void ComputeBubbleInvariants(const HarmonicBasis& basis, const Eigen::MatrixXd& cell_values,
                             float* out);

}  // namespace topos

#endif  // TOPOS_CORE_BUBBLE_INVARIANTS_H_
