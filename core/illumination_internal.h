// Internals of core/illumination.h: one function per method plus the pieces
// the tests check on their own (the Wiener line solver, the gamma-DCT
// intensity before its contrast stretch, the adaptive-gamma lookup table).
//
// Not part of the public API. Every function here assumes its input has
// already been validated by ApplyIllumination (non-empty, 2-D, CV_8UC3 BGR or
// CV_8UC1 where stated, options valid) and may throw cv::Exception on
// allocation failure; ApplyIllumination turns that into a Status. All
// functions are pure and thread-safe.
#ifndef TOPOS_CORE_ILLUMINATION_INTERNAL_H_
#define TOPOS_CORE_ILLUMINATION_INTERNAL_H_

#include <cstdint>
#include <vector>

#include "core/illumination.h"
#include "opencv2/core.hpp"

namespace topos::illumination_internal {

// ---- Shared helpers (illumination_common.cc) -------------------------------

// Below this spread (in the units of the image) an image counts as constant
// and is not stretched: dividing by a spread of float rounding noise would
// turn noise into full-range contrast.
inline constexpr double kMinStretchRange = 1e-6;

// The affine map x -> clamp(x * scale + shift, 0, 1) of a contrast stretch.
struct UnitStretch {
  float scale = 1.0f;
  float shift = 0.0f;
};

// The min-max stretch of a CV_32FC1 image onto [0, 1] (min -> 0, max -> 1);
// for a constant image, the map to `constant_value`.
UnitStretch FitUnitStretch(const cv::Mat& image, float constant_value);

// The same from a known minimum and maximum.
UnitStretch UnitStretchFor(double lowest, double highest, float constant_value);

// Applies FitUnitStretch(image, constant_value) to `image` in place.
void StretchToUnitRange(cv::Mat& image, float constant_value);

// HSV value V = max(B, G, R) of a CV_8UC3 BGR frame, as CV_8UC1.
cv::Mat ValueChannel(const cv::Mat& bgr);

// Rebuilds a colour image from `bgr` (CV_8UC3, whose ValueChannel is `value`)
// with its HSV value replaced by stretch(intensity) (`intensity` CV_32FC1)
// while hue and saturation stay as they were: every channel is scaled by
// new_value / old_value. Pixels that were black (V = 0, no hue) become grey
// of the new value. Returns CV_32FC3 in [0, 1].
cv::Mat ReplaceValue(const cv::Mat& bgr, const cv::Mat& value, const cv::Mat& intensity,
                     UnitStretch stretch);

// What a method that changes only the HSV value (gamma DCT, adaptive gamma)
// computes before ReplaceValue: V of the frame (CV_8UC1), the new intensity
// (CV_32FC1) and its stretch onto [0, 1].
struct ValueReplacement {
  cv::Mat value;
  cv::Mat intensity;
  UnitStretch stretch;
};

// ReplaceValue's output reduced, pixel by pixel in one pass and without
// the CV_32FC3 image, to the two planes the descriptor reads
// (IlluminatedPlanes): its BGR -> grey with OpenCV's weights, and its
// 8-bit form rounded as convertTo(CV_8U, 255) rounds. Buffers of the right
// size in `out` are reused.
void ReplaceValuePlanes(const cv::Mat& bgr, const ValueReplacement& replacement,
                        IlluminatedPlanes* out);

// One row (`n` pixels) of ReplaceValuePlanes.
void ReplaceValuePlanesRow(const uint8_t* bgr, const uint8_t* value, const float* intensity,
                           UnitStretch stretch, int n, float* grey, uint8_t* colour8);

// ---- The six methods: frame (CV_8UC3 BGR) -> image ---------------------------

// frame / 255, CV_32FC3.
cv::Mat ApplyNone(const cv::Mat& bgr);

// Histogram equalisation of the luma Y (ITU-R BT.601, as in YCbCr) with Cb and
// Cr held fixed, CV_32FC3 (illumination_histogram.cc).
cv::Mat ApplyHistogramEqualization(const cv::Mat& bgr);

// Gamma-normalised DCT on V, recombined with H and S, CV_32FC3
// (illumination_gamma_dct.cc). ApplyGammaDct is
// ReplaceValue(GammaDctValue(...)).
cv::Mat ApplyGammaDct(const cv::Mat& bgr, const IlluminationOptions& options);
ValueReplacement GammaDctValue(const cv::Mat& bgr, const IlluminationOptions& options);

// Log-chromaticity of a narrow-band camera, CV_32FC1 (illumination_camera_model.cc).
// Accepts CV_8UC1 too (then R = G = B and the result is 0 everywhere).
cv::Mat ApplyCameraModel(const cv::Mat& frame, const IlluminationOptions& options);

// Reflectance by Wiener filtering of log grey, CV_32FC1 (illumination_wiener.cc).
// Accepts CV_8UC1 (used as the grey image) or CV_8UC3.
cv::Mat ApplyWiener(const cv::Mat& frame, const IlluminationOptions& options);

// Adaptive gamma on V, recombined with H and S, CV_32FC3
// (illumination_adaptive_gamma.cc). ApplyAdaptiveGamma is
// ReplaceValue(AdaptiveGammaValue(...)).
cv::Mat ApplyAdaptiveGamma(const cv::Mat& bgr, const IlluminationOptions& options);
ValueReplacement AdaptiveGammaValue(const cv::Mat& bgr, const IlluminationOptions& options);

// ---- Pieces exposed for tests -------------------------------------------------

// Gamma DCT: the intensity V^gamma with its first `low_frequencies` non-DC
// DCT coefficients (zig-zag order) scaled and its DC set to
// mean^gamma * sqrt(N1 N2) -- i.e. before the contrast stretch. `value` is
// CV_8UC1 (HSV V); returns CV_32FC1. Its mean is exactly mean^gamma.
cv::Mat GammaDctIntensity(const cv::Mat& value, const IlluminationOptions& options);

// The first `count` non-DC frequencies (row, column) of an n_rows x n_cols
// DCT in JPEG zig-zag order, skipping those outside the matrix.
std::vector<cv::Point> ZigZagLowFrequencies(int n_rows, int n_cols, int count);

// Wiener: the reflectance f - (eta_rows + eta_cols) / 2 before min-max, from a
// CV_8UC1 grey image; CV_32FC1. eta solves (zeta I + D^T D) eta = zeta f on
// every row and every column (Thomas algorithm, O(n) per line).
cv::Mat WienerReflectance(const cv::Mat& grey, double zeta);

// Adaptive gamma: the table (v / 255)^(gamma0 + delta_gamma * m) for the
// integer box means m = 0..255 (row m, column v), 257 x 256 CV_32FC1. Row 256
// repeats row 255 so that interpolating at m = 255 (weight 0 on row 256)
// needs no branch. Non-integer means interpolate linearly between rows.
cv::Mat AdaptiveGammaTable(const IlluminationOptions& options);

// Adaptive gamma: V^p before the contrast stretch, from CV_8UC1 V; CV_32FC1.
// The second form also reports its minimum and maximum.
cv::Mat AdaptiveGammaIntensity(const cv::Mat& value, const IlluminationOptions& options);
cv::Mat AdaptiveGammaIntensity(const cv::Mat& value, const IlluminationOptions& options,
                               float& lowest, float& highest);

}  // namespace topos::illumination_internal

#endif  // TOPOS_CORE_ILLUMINATION_INTERNAL_H_
