// A literal, slow reference implementation of the bubble descriptor, for
// tests only: it follows the formulas of core/bubble_descriptor.h (thesis
// appendix A) step by step, with none of the fast path's algebra
// (full-resolution cv::filter2D per filter, the normalised response per
// pixel, per-cell means by looping over pixels and looking their angles up
// with std::atan2, and the double-Fourier sums cell by cell with std::cos and
// std::sin). It shares only the filter kernels and the options with the code
// under test.
#ifndef TOPOS_TESTS_CORE_BUBBLE_REFERENCE_H_
#define TOPOS_TESTS_CORE_BUBBLE_REFERENCE_H_

#include <map>
#include <utility>
#include <vector>

#include "core/bubble_descriptor.h"
#include "core/filter_bank.h"
#include "core/frame_features.h"
#include "opencv2/core.hpp"

namespace topos::testing {

// A reduced bubble: (pan degree, tilt degree) -> mean value of the cell.
using ReferenceSurface = std::map<std::pair<int, int>, double>;

// The 100 log1p invariants of a reduced bubble, literally.
std::vector<double> ReferenceInvariants(const ReferenceSurface& surface);

// Steps 3-4 of BubbleDescriptor (from the illuminated working-size image and
// the working-size frame it came from). Aborts the test on malformed input.
FrameFeatures ReferenceFromIlluminated(const BubbleDescriptorOptions& options,
                                       const FilterBank& bank, const cv::Mat& illuminated,
                                       const cv::Mat& working_frame);

// The whole pipeline: resize to the working width, ApplyIllumination, then
// ReferenceFromIlluminated. `frame` must be valid.
FrameFeatures ReferenceCompute(const BubbleDescriptorOptions& options, const FilterBank& bank,
                               const cv::Mat& frame);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_CORE_BUBBLE_REFERENCE_H_
