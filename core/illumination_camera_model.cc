// Log-chromaticity of a narrow-band camera (thesis §2.5, Maddern et al.):
// A = log G - alpha log B - (1 - alpha) log R.
//
// The weights sum to zero, so a global scale of the three channels (exposure,
// illuminant intensity) cancels exactly in A. Channels are read as
// (c + 1) / 256 so that log(0) cannot occur; that offset breaks the
// cancellation only by log((k c + 1) / (k (c + 1))), i.e. in the darkest
// pixels, where sensor noise dominates anyway.
#include <array>
#include <cmath>

#include "core/illumination_internal.h"

namespace topos::illumination_internal {

cv::Mat ApplyCameraModel(const cv::Mat& frame, const IlluminationOptions& options) {
  CV_Assert(frame.type() == CV_8UC3 || frame.type() == CV_8UC1);
  cv::Mat out(frame.size(), CV_32FC1);
  if (frame.channels() == 1) {  // R = G = B: A is 0 everywhere
    out.setTo(0.0f);
    return out;
  }
  // The three weighted logs as tables over the 8-bit value.
  const double alpha = options.camera_alpha;
  std::array<float, 256> log_g{}, log_b{}, log_r{};
  for (int c = 0; c < 256; ++c) {
    const double log_c = std::log((c + 1.0) / 256.0);
    log_g[c] = static_cast<float>(log_c);
    log_b[c] = static_cast<float>(alpha * log_c);
    log_r[c] = static_cast<float>((1.0 - alpha) * log_c);
  }
  for (int y = 0; y < frame.rows; ++y) {
    const uint8_t* in = frame.ptr<uint8_t>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < frame.cols; ++x) {
      o[x] = log_g[in[3 * x + 1]] - log_b[in[3 * x]] - log_r[in[3 * x + 2]];
    }
  }
  StretchToUnitRange(out, 0.0f);
  return out;
}

}  // namespace topos::illumination_internal
