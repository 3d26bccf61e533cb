// Adaptive gamma correction (thesis §2.7): V^p(u) = (V(u) / 255)^gamma(u),
// gamma(u) = gamma0 + delta_gamma * V'(u), V' the box mean of V around u;
// stretched to [0, 1] and put back under the original hue and saturation.
//
// No per-pixel pow(): V is 8-bit, so (v / 255)^gamma is a table lookup once
// gamma is fixed, and gamma is linear in V'. The table holds every integer
// mean 0..255 (built by repeated multiplication, x^(g0 + d (m + 1)) =
// x^(g0 + d m) * x^d, so it costs 256 pow() calls, not 65 536), and a
// fractional mean interpolates linearly between two rows; the error bound is
// in core/illumination.h.
#include <algorithm>
#include <cmath>

#include "core/illumination_internal.h"
#include "opencv2/imgproc.hpp"

namespace topos::illumination_internal {

cv::Mat AdaptiveGammaTable(const IlluminationOptions& options) {
  cv::Mat table(257, 256, CV_32FC1);
  for (int v = 0; v < 256; ++v) {
    const double x = v / 255.0;
    double power = std::pow(x, options.ag_gamma0);  // x^(gamma0 + delta * m)
    const double step = std::pow(x, options.ag_delta_gamma);
    if (v == 0) power = 0.0;  // 0^gamma = 0 for every gamma > 0
    for (int m = 0; m < 256; ++m) {
      table.at<float>(m, v) = static_cast<float>(power);
      power *= step;
    }
    table.at<float>(256, v) = table.at<float>(255, v);
  }
  return table;
}

cv::Mat AdaptiveGammaIntensity(const cv::Mat& value, const IlluminationOptions& options) {
  CV_Assert(value.type() == CV_8UC1);
  const int side = 2 * options.ag_neighbourhood_radius + 1;
  cv::Mat local_mean;  // V' in [0, 255], CV_32F
  cv::boxFilter(value, local_mean, CV_32F, cv::Size(side, side), cv::Point(-1, -1),
                /*normalize=*/true, cv::BORDER_REFLECT_101);
  const cv::Mat table = AdaptiveGammaTable(options);
  const float* t = table.ptr<float>(0);

  cv::Mat out(value.size(), CV_32FC1);
  for (int y = 0; y < value.rows; ++y) {
    const uint8_t* v = value.ptr<uint8_t>(y);
    const float* m = local_mean.ptr<float>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < value.cols; ++x) {
      // Box means of 8-bit values lie in [0, 255] (up to float rounding,
      // which the duplicated row 256 absorbs); clamp guards the index anyway.
      const float mean = std::clamp(m[x], 0.0f, 255.0f);
      const int row = static_cast<int>(mean);
      const float weight = mean - static_cast<float>(row);
      const float* lower = t + row * 256 + v[x];
      o[x] = lower[0] + weight * (lower[256] - lower[0]);
    }
  }
  return out;
}

cv::Mat ApplyAdaptiveGamma(const cv::Mat& bgr, const IlluminationOptions& options) {
  const cv::Mat value = ValueChannel(bgr);
  cv::Mat intensity = AdaptiveGammaIntensity(value, options);
  // A flat image keeps its corrected value rather than turning black.
  StretchToUnitRange(intensity, std::clamp(intensity.at<float>(0, 0), 0.0f, 1.0f));
  return ReplaceValue(bgr, value, intensity);
}

}  // namespace topos::illumination_internal
