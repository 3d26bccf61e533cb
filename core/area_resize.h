// ResizeArea: cv::resize(src, dst, size, 0, 0, cv::INTER_AREA), the same
// result bit for bit, made faster where the descriptor needs it.
//
// Shrinking by a factor that is not an integer on both axes (960 x 540 ->
// 640 x 360 for the working frame, 640 x 480 -> 128 x 64 for the gradient
// block) takes OpenCV 4.6's general area path: a scalar loop that, for every
// source row, clears a row buffer, adds each source pixel into it through an
// index table, and then folds the buffer into the output rows. About 1.9 ms
// for a 960 x 540 colour frame on the project's VM, more than decoding it.
// Here the same weights (every output pixel the coverage-weighted mean of
// its source rectangle), in the same order of floating-point operations
// (each output value sums its row taps left to right, then its rows top to
// bottom, multiplying and adding separately: this file is compiled without
// contraction into fused multiply-adds), so the output is identical
// (tests/core/area_resize_test.cc compares with cv::resize) -- only without
// the per-row clearing, with the taps of each output value in one place and
// the row folding vectorised.
//
// Every other case (enlarging, integer factors on both axes, which OpenCV
// serves with its fast block-mean path, other types) is cv::resize itself.
//
// Thread-safe: no state.
#ifndef TOPOS_CORE_AREA_RESIZE_H_
#define TOPOS_CORE_AREA_RESIZE_H_

#include "opencv2/core.hpp"

namespace topos {

// `src`: any non-empty 2-D image; the fast path covers CV_8UC1, CV_8UC3 and
// CV_32FC1. `dst` is (re)allocated to `size` unless it already has that
// size and type; it must not share data with `src`. Throws cv::Exception as
// cv::resize does.
void ResizeArea(const cv::Mat& src, cv::Size size, cv::Mat& dst);

}  // namespace topos

#endif  // TOPOS_CORE_AREA_RESIZE_H_
