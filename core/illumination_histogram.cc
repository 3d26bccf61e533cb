// Histogram equalisation of the luma only (thesis §2.3).
//
// In YCbCr, R, G and B are Y plus fixed combinations of Cb and Cr, so
// replacing Y by Y' with Cb and Cr unchanged adds Y' - Y to every channel.
// That is what this computes, in float, from the exact luma: the result is
// the BGR -> YCbCr -> equalise Y -> BGR round trip without the 8-bit
// quantisations of cv::cvtColor, so chroma (and hue) is kept as well as the
// [0, 1] range allows (channels pushed out of range are clipped).
//
// The equalisation is the classic one (as cv::equalizeHist): the 8-bit luma
// level k maps to (cdf(k) - cdf(k_min)) / (N - count(k_min)), k_min the
// darkest level present, kept in float instead of rounded to 8 bits. A
// constant image is left as it is.
#include <algorithm>
#include <array>

#include "core/illumination_internal.h"
#include "core/illumination_simd.h"
#include "opencv2/imgproc.hpp"

namespace topos::illumination_internal {
namespace {

// Target luma in [0, 1] for each 8-bit luma level of `luma8`.
std::array<float, 256> EqualisationTable(const cv::Mat& luma8) {
  std::array<int64_t, 256> histogram{};
  for (int y = 0; y < luma8.rows; ++y) {
    const uint8_t* l = luma8.ptr<uint8_t>(y);
    for (int x = 0; x < luma8.cols; ++x) ++histogram[l[x]];
  }
  std::array<float, 256> table{};
  for (int k = 0; k < 256; ++k) table[k] = static_cast<float>(k) / 255.0f;
  int darkest = 0;
  while (histogram[darkest] == 0) ++darkest;  // the image is not empty
  const int64_t total = static_cast<int64_t>(luma8.total());
  if (histogram[darkest] == total) return table;  // constant: nothing to spread
  const double scale = 1.0 / static_cast<double>(total - histogram[darkest]);
  int64_t cumulative = 0;
  table[darkest] = 0.0f;
  for (int k = darkest + 1; k < 256; ++k) {
    cumulative += histogram[k];
    table[k] = static_cast<float>(static_cast<double>(cumulative) * scale);
  }
  return table;
}

}  // namespace

cv::Mat ApplyHistogramEqualization(const cv::Mat& bgr) {
  CV_Assert(bgr.type() == CV_8UC3);
  // cv::COLOR_BGR2GRAY is the BT.601 luma of YCbCr: 0.299 R + 0.587 G + 0.114 B.
  cv::Mat luma8;
  cv::cvtColor(bgr, luma8, cv::COLOR_BGR2GRAY);
  const std::array<float, 256> target = EqualisationTable(luma8);

  constexpr float kInv255 = 1.0f / 255.0f;
  constexpr float kB = 0.114f * kInv255, kG = 0.587f * kInv255, kR = 0.299f * kInv255;
  cv::Mat out(bgr.size(), CV_32FC3);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    const uint8_t* l = luma8.ptr<uint8_t>(y);
    float* o = out.ptr<float>(y);
    int x = 0;
    const cv::v_float32x4 zero = cv::v_setzero_f32(), one = cv::v_setall_f32(1.0f);
    const cv::v_float32x4 inv = cv::v_setall_f32(kInv255), vb = cv::v_setall_f32(kB),
                          vg = cv::v_setall_f32(kG), vr = cv::v_setall_f32(kR);
    for (; x <= bgr.cols - kSimdBytes; x += kSimdBytes) {
      cv::v_uint8x16 b8, g8, r8;
      cv::v_load_deinterleave(in + 3 * x, b8, g8, r8);
      cv::v_float32x4 b[4], g[4], r[4];
      WidenToFloat(b8, b);
      WidenToFloat(g8, g);
      WidenToFloat(r8, r);
      cv::v_int32x4 level[4];
      WidenToInt(cv::v_load(l + x), level);
      for (int j = 0; j < 4; ++j) {
        const cv::v_float32x4 luma = cv::v_muladd(vb, b[j], cv::v_muladd(vg, g[j], vr * r[j]));
        const cv::v_float32x4 delta = cv::v_lut(target.data(), level[j]) - luma;
        cv::v_store_interleave(o + 3 * (x + 4 * j),
                               cv::v_min(cv::v_max(cv::v_muladd(b[j], inv, delta), zero), one),
                               cv::v_min(cv::v_max(cv::v_muladd(g[j], inv, delta), zero), one),
                               cv::v_min(cv::v_max(cv::v_muladd(r[j], inv, delta), zero), one));
      }
    }
    for (; x < bgr.cols; ++x) {
      const float b = in[3 * x], g = in[3 * x + 1], r = in[3 * x + 2];
      // The shift is measured from the exact luma so Cb and Cr stay exact.
      const float delta = target[l[x]] - (kB * b + kG * g + kR * r);
      o[3 * x] = std::clamp(b * kInv255 + delta, 0.0f, 1.0f);
      o[3 * x + 1] = std::clamp(g * kInv255 + delta, 0.0f, 1.0f);
      o[3 * x + 2] = std::clamp(r * kInv255 + delta, 0.0f, 1.0f);
    }
  }
  return out;
}

}  // namespace topos::illumination_internal
