// Helpers shared by the illumination methods: contrast stretch, the HSV value
// channel, and putting a new value back under the original hue and saturation.
#include <algorithm>
#include <array>

#include "core/illumination_internal.h"

namespace topos::illumination_internal {

void StretchToUnitRange(cv::Mat& image, float constant_value) {
  CV_Assert(image.type() == CV_32FC1);
  double lo = 0.0;
  double hi = 0.0;
  cv::minMaxLoc(image, &lo, &hi);
  if (!(hi - lo >= kMinStretchRange)) {  // also catches NaN, which must not exist
    image.setTo(constant_value);
    return;
  }
  const float min_value = static_cast<float>(lo);
  const float scale = static_cast<float>(1.0 / (hi - lo));
  for (int y = 0; y < image.rows; ++y) {
    float* row = image.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      // x - min >= 0 exactly in floating point; only the top can round past 1.
      row[x] = std::min((row[x] - min_value) * scale, 1.0f);
    }
  }
}

cv::Mat ValueChannel(const cv::Mat& bgr) {
  CV_Assert(bgr.type() == CV_8UC3);
  cv::Mat value(bgr.size(), CV_8UC1);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    uint8_t* out = value.ptr<uint8_t>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      out[x] = std::max(in[3 * x], std::max(in[3 * x + 1], in[3 * x + 2]));
    }
  }
  return value;
}

cv::Mat ReplaceValue(const cv::Mat& bgr, const cv::Mat& value, const cv::Mat& new_value) {
  CV_Assert(bgr.type() == CV_8UC3 && value.type() == CV_8UC1 && new_value.type() == CV_32FC1);
  CV_Assert(bgr.size() == value.size() && bgr.size() == new_value.size());
  // 1 / v for every 8-bit value, so the per-pixel work is multiplications.
  // inv[0] is unused: black pixels take the branch below.
  static const std::array<float, 256> kInverse = [] {
    std::array<float, 256> inv{};
    for (int v = 1; v < 256; ++v) inv[v] = 1.0f / static_cast<float>(v);
    return inv;
  }();
  cv::Mat out(bgr.size(), CV_32FC3);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    const uint8_t* v = value.ptr<uint8_t>(y);
    const float* nv = new_value.ptr<float>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      if (v[x] == 0) {  // no hue to keep: grey of the new value
        o[3 * x] = o[3 * x + 1] = o[3 * x + 2] = nv[x];
        continue;
      }
      const float factor = nv[x] * kInverse[v[x]];
      // in[c] <= v[x], so every channel stays within [0, new value].
      o[3 * x] = std::min(in[3 * x] * factor, nv[x]);
      o[3 * x + 1] = std::min(in[3 * x + 1] * factor, nv[x]);
      o[3 * x + 2] = std::min(in[3 * x + 2] * factor, nv[x]);
    }
  }
  return out;
}

cv::Mat ApplyNone(const cv::Mat& bgr) {
  cv::Mat out;
  bgr.convertTo(out, CV_32F, 1.0 / 255.0);
  return out;
}

}  // namespace topos::illumination_internal
