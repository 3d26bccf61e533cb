// Adaptive gamma correction (thesis §2.7): V^p(u) = (V(u) / 255)^gamma(u),
// gamma(u) = gamma0 + delta_gamma * V'(u), V' the box mean of V around u;
// stretched to [0, 1] and put back under the original hue and saturation.
//
// No per-pixel pow(): V is 8-bit, so (v / 255)^gamma is a table lookup once
// gamma is fixed, and gamma is linear in V'. The table holds every integer
// mean 0..255 (built by repeated multiplication, x^(g0 + d (m + 1)) =
// x^(g0 + d m) * x^d, so it costs 512 pow() calls, not 65 536, and is cached
// per thread), and a fractional mean interpolates linearly between two rows;
// the error bound is in core/illumination.h.
#include <algorithm>
#include <cmath>

#include "core/illumination_internal.h"
#include "core/illumination_simd.h"
#include "opencv2/imgproc.hpp"

namespace topos::illumination_internal {

cv::Mat AdaptiveGammaTable(const IlluminationOptions& options) {
  cv::Mat table(257, 256, CV_32FC1);
  // Row by row: row m + 1 = row m * x^delta, in double so 255 steps add no
  // visible error.
  double power[256], step[256];
  for (int v = 0; v < 256; ++v) {
    const double x = v / 255.0;
    power[v] = v == 0 ? 0.0 : std::pow(x, options.ag_gamma0);  // 0^gamma = 0, gamma > 0
    step[v] = v == 0 ? 0.0 : std::pow(x, options.ag_delta_gamma);
  }
  for (int m = 0; m < 256; ++m) {
    float* row = table.ptr<float>(m);
    for (int v = 0; v < 256; ++v) {
      row[v] = static_cast<float>(power[v]);
      power[v] *= step[v];
    }
  }
  table.row(255).copyTo(table.row(256));
  return table;
}

namespace {

// The table for the options' (gamma0, delta_gamma), rebuilt only when they
// change; one per thread, so no locking.
const cv::Mat& CachedTable(const IlluminationOptions& options) {
  thread_local double gamma0 = -1.0;
  thread_local double delta_gamma = 0.0;
  thread_local cv::Mat table;
  if (table.empty() || gamma0 != options.ag_gamma0 || delta_gamma != options.ag_delta_gamma) {
    table = AdaptiveGammaTable(options);
    gamma0 = options.ag_gamma0;
    delta_gamma = options.ag_delta_gamma;
  }
  return table;
}

}  // namespace

cv::Mat AdaptiveGammaIntensity(const cv::Mat& value, const IlluminationOptions& options) {
  float lowest, highest;
  return AdaptiveGammaIntensity(value, options, lowest, highest);
}

cv::Mat AdaptiveGammaIntensity(const cv::Mat& value, const IlluminationOptions& options,
                               float& lowest, float& highest) {
  CV_Assert(value.type() == CV_8UC1);
  const int side = 2 * options.ag_neighbourhood_radius + 1;
  cv::Mat local_mean;  // V' in [0, 255], CV_32F
  cv::boxFilter(value, local_mean, CV_32F, cv::Size(side, side), cv::Point(-1, -1),
                /*normalize=*/true, cv::BORDER_REFLECT_101);
  const float* t = CachedTable(options).ptr<float>(0);

  // Box means of 8-bit values lie in [0, 255] up to float rounding, which
  // the duplicated row 256 absorbs; the clamp keeps the index in the table
  // whatever happens.
  const cv::v_float32x4 zero = cv::v_setzero_f32(), top = cv::v_setall_f32(255.0f);
  cv::Mat out(value.size(), CV_32FC1);
  // The min and max for the stretch come for free here (V^p >= 0, <= 1).
  cv::v_float32x4 low = cv::v_setall_f32(1.0f), high = zero;
  lowest = 1.0f;
  highest = 0.0f;
  for (int y = 0; y < value.rows; ++y) {
    const uint8_t* v = value.ptr<uint8_t>(y);
    const float* m = local_mean.ptr<float>(y);
    float* o = out.ptr<float>(y);
    int x = 0;
    for (; x <= value.cols - kSimdBytes; x += kSimdBytes) {
      cv::v_int32x4 column[4];
      WidenToInt(cv::v_load(v + x), column);
      for (int j = 0; j < 4; ++j) {
        const cv::v_float32x4 mean = cv::v_min(cv::v_max(cv::v_load(m + x + 4 * j), zero), top);
        const cv::v_int32x4 row = cv::v_trunc(mean);
        const cv::v_float32x4 weight = mean - cv::v_cvt_f32(row);
        const cv::v_int32x4 index = (row << 8) + column[j];
        const cv::v_float32x4 lower = cv::v_lut(t, index);
        const cv::v_float32x4 upper = cv::v_lut(t + 256, index);
        const cv::v_float32x4 result = cv::v_muladd(weight, upper - lower, lower);
        low = cv::v_min(low, result);
        high = cv::v_max(high, result);
        cv::v_store(o + x + 4 * j, result);
      }
    }
    for (; x < value.cols; ++x) {
      const float mean = std::clamp(m[x], 0.0f, 255.0f);
      const int row = static_cast<int>(mean);
      const float weight = mean - static_cast<float>(row);
      const float* lower = t + row * 256 + v[x];
      o[x] = lower[0] + weight * (lower[256] - lower[0]);
      lowest = std::min(lowest, o[x]);
      highest = std::max(highest, o[x]);
    }
  }
  lowest = std::min(lowest, cv::v_reduce_min(low));
  highest = std::max(highest, cv::v_reduce_max(high));
  return out;
}

ValueReplacement AdaptiveGammaValue(const cv::Mat& bgr, const IlluminationOptions& options) {
  ValueReplacement out;
  out.value = ValueChannel(bgr);
  float lowest, highest;
  out.intensity = AdaptiveGammaIntensity(out.value, options, lowest, highest);
  // A flat image keeps its corrected value rather than turning black.
  const float flat = std::clamp(out.intensity.at<float>(0, 0), 0.0f, 1.0f);
  out.stretch = UnitStretchFor(lowest, highest, flat);
  return out;
}

cv::Mat ApplyAdaptiveGamma(const cv::Mat& bgr, const IlluminationOptions& options) {
  const ValueReplacement replacement = AdaptiveGammaValue(bgr, options);
  return ReplaceValue(bgr, replacement.value, replacement.intensity, replacement.stretch);
}

}  // namespace topos::illumination_internal
