// Illumination invariance (thesis chapter 2): six pure functions from a
// camera frame to the image the descriptor is computed on.
//
// Every function here is pure and thread-safe: it reads its inputs and
// allocates its output.
#ifndef TOPOS_CORE_ILLUMINATION_H_
#define TOPOS_CORE_ILLUMINATION_H_

#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "opencv2/core.hpp"

namespace topos {

enum class IlluminationMethod {
  kNone = 0,                   // the frame as it is
  kHistogramEqualization = 1,  // equalise Y of YCbCr only (§2.3)
  kGammaDct = 2,               // gamma, damped low DCT frequencies (§2.4)
  kCameraModel = 3,            // log-chromaticity of narrow-band sensors (§2.5), 1 channel
  kWiener = 4,                 // reflectance by Wiener filtering (§2.6), 1 channel
  kAdaptiveGamma = 5,          // the thesis's proposal (§2.7), the default
};

// Stable lower-case names ("none", "histogram_equalization", "gamma_dct",
// "camera_model", "wiener", "adaptive_gamma"), used by configs and CLIs.
std::string_view IlluminationMethodName(IlluminationMethod method);
absl::StatusOr<IlluminationMethod> ParseIlluminationMethod(std::string_view name);

// True for the methods whose output has a single channel (camera model,
// Wiener): they carry no hue of their own.
bool IsSingleChannel(IlluminationMethod method);

struct IlluminationOptions {
  IlluminationMethod method = IlluminationMethod::kAdaptiveGamma;

  // Gamma-normalised DCT (§2.4): V^gamma, the first `gdct_low_frequencies`
  // non-DC coefficients (zig-zag order) scaled by `gdct_low_frequency_scale`,
  // DC set to mean^gamma * sqrt(N1 N2), contrast stretch.
  //
  // Only DC and a handful of low frequencies change, so the inverse DCT of
  // the change is a sum of a few separable cosines: the result is computed
  // exactly that way (projections on those cosine pairs), with the
  // orthonormal DCT-II of the true N1 x N2 size -- odd sizes and 1 x 1
  // included, no padding. It equals dct -> modify -> idct (tested against
  // cv::dct) at O(N1 N2 sqrt(N_T)) instead of a full transform.
  // gamma > 0, N_T in [0, kMaxLowFrequencies], scale >= 0, mean in (0, 1].
  double gdct_gamma = 0.45;
  int gdct_low_frequencies = 5;
  // The cost grows with sqrt(N_T); beyond a few thousand the "low" band is
  // no longer low and the option is almost certainly a mistake.
  static constexpr int kMaxLowFrequencies = 4096;
  double gdct_low_frequency_scale = 0.5;
  double gdct_mean = 0.3;

  // Camera model (§2.5): log G - alpha log B - (1 - alpha) log R, with each
  // 8-bit channel c taken as (c + 1) / 256 so that log(0) cannot occur (this
  // also damps the noise of near-black pixels, where log is steepest); then
  // min-max to [0, 1], a constant image giving 0. alpha in [0, 1].
  double camera_alpha = 0.3975;

  // Wiener filtering (§2.6): f = log grey (grey 0 taken as 1), then
  // (zeta I + D^T D) eta = zeta f per row and per column (thesis eq. 2.9
  // misprints the right side as 0.50 f), reflectance f - eta averaged over
  // both directions, min-max to [0, 1] (constant image -> 0). zeta > 0.
  double wiener_zeta = 0.05;

  // Adaptive gamma (§2.7): gamma(u) = gamma0 + delta_gamma * V'(u), V' the
  // mean of V (0..255) over a (2r+1) x (2r+1) neighbourhood, r = radius.
  //
  // The thesis leaves the neighbourhood open. r = 7 (15 x 15, about 2 % of
  // a 640-pixel width) is wide enough that V' measures the local illumination
  // rather than the pixel's own texture -- with r = 0 or 1, gamma follows
  // every edge and flattens the detail the descriptor needs -- and narrow
  // enough that a shadow or a lamp still gets its own gamma. The cost does not
  // depend on r (box filter, O(1) per pixel). At the image border the window
  // is mirrored (BORDER_REFLECT_101), so every window holds (2r+1)^2 pixels.
  // The value is argued, not tuned: on a crude GardensPoint day -> night
  // thumbnail-matching proxy, r in [0, 31] made no measurable difference; the
  // evaluation with the real descriptor should settle it.
  //
  // Speed without per-pixel pow(): (v / 255)^gamma is tabulated for every
  // 8-bit v and every integer mean 0..255, and a fractional mean interpolates
  // linearly between the two neighbouring rows. The interpolation error in
  // V^p is at most delta_gamma^2 / 8 * max |x^g ln^2 x| <= 3e-5 for the
  // defaults (well below half an 8-bit level, 2e-3), before the stretch.
  double ag_gamma0 = 0.4;
  double ag_delta_gamma = (2.5 - 0.4) / 255.0;
  int ag_neighbourhood_radius = 7;
  // Upper bound for ag_neighbourhood_radius (keeps the box sums in int32).
  static constexpr int kMaxNeighbourhoodRadius = 1000;

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

// Applies options.method to `frame` (CV_8UC3 BGR, or CV_8UC1 grey taken as
// R = G = B; any size >= 1x1).
//
// Returns CV_32FC3 BGR in [0, 1] for the colour methods (none, histogram
// equalisation, gamma DCT, adaptive gamma) and CV_32FC1 in [0, 1] for the
// single-channel ones (camera model, Wiener). Never NaN or Inf. A flat image
// has no contrast to stretch: gamma DCT then sets V to mean^gamma, adaptive
// gamma to its corrected value (hue and saturation kept), camera model and
// Wiener give 0. Grey input gives R = G = B outputs (camera model: 0).
// Errors: INVALID_ARGUMENT for an empty frame, an unsupported type or channel
// count, or invalid options; RESOURCE_EXHAUSTED when the output cannot be
// allocated; INTERNAL for any other OpenCV failure (none is expected).
absl::StatusOr<cv::Mat> ApplyIllumination(const cv::Mat& frame, const IlluminationOptions& options);

// The two images the bubble descriptor reads from ApplyIllumination's
// output (core/bubble_descriptor.h): its grey and its 8-bit colour.
struct IlluminatedPlanes {
  // CV_32FC1 in [0, 1]: cv::cvtColor(BGR2GRAY) of the colour output, or the
  // single-channel output itself.
  cv::Mat grey;
  // CV_8UC3 BGR: the colour output converted with convertTo(CV_8U, 255)
  // (rounded to nearest, saturated). Empty for the single-channel methods.
  cv::Mat colour8;
};

// The planes of ApplyIllumination(frame, options), for every method equal to
// PlanesOfIlluminated of it. Gamma DCT and adaptive gamma change only the
// HSV value, so for them the planes are made straight from the new value, in
// one pass, without the CV_32FC3 image (12 bytes a pixel written, then read
// twice): colour8 bit for bit, grey up to float rounding (the grey weights
// are applied in another order; tests/core/illumination_test.cc). Buffers
// of the right size already in `out` are reused. Errors as
// ApplyIllumination; on error `out` is unspecified.
absl::Status ApplyIlluminationPlanes(const cv::Mat& frame, const IlluminationOptions& options,
                                     IlluminatedPlanes* out);

// The planes of an ApplyIllumination output (CV_32FC3 or CV_32FC1, values
// in [0, 1]) the plain way: cv::cvtColor and convertTo. The reference of
// ApplyIlluminationPlanes.
void PlanesOfIlluminated(const cv::Mat& illuminated, IlluminatedPlanes* out);

}  // namespace topos

#endif  // TOPOS_CORE_ILLUMINATION_H_
