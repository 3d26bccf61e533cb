// Helpers shared by the illumination methods: contrast stretch, the HSV value
// channel, and putting a new value back under the original hue and saturation.
#include <algorithm>

#include "absl/base/attributes.h"
#include "core/illumination_internal.h"
#include "core/illumination_simd.h"

namespace topos::illumination_internal {
namespace {

// The value of a pixel after the stretch, clamped to [0, 1].
float StretchedValue(float intensity, UnitStretch stretch) {
  return std::clamp(intensity * stretch.scale + stretch.shift, 0.0f, 1.0f);
}

// One channel of a pixel under its new value: scaled by new / old value
// (channel <= old value, so the result is <= new, clamped against
// rounding); a black pixel has no hue and becomes grey.
float ReplacedChannel(uint8_t channel, uint8_t old_value, float new_value) {
  return old_value == 0
             ? new_value
             : std::min(channel * (new_value / static_cast<float>(old_value)), new_value);
}

// The stretch as vectors.
struct StretchLanes {
  explicit StretchLanes(UnitStretch stretch)
      : scale(cv::v_setall_f32(stretch.scale)), shift(cv::v_setall_f32(stretch.shift)) {}
  cv::v_float32x4 scale;
  cv::v_float32x4 shift;
  cv::v_float32x4 zero = cv::v_setzero_f32();
  cv::v_float32x4 one = cv::v_setall_f32(1.0f);
};

// The replaced channels of 16 pixels, each as four float vectors (pixels
// 0-3, 4-7, 8-11, 12-15).
struct Replaced16 {
  cv::v_float32x4 b[4], g[4], r[4];
};

// StretchedValue and ReplacedChannel for the 16 pixels at `bgr` (48 bytes),
// `old_value` (16) and `intensity` (16 floats): the one vector kernel of
// ReplaceValue and ReplaceValuePlanesRow, so both give the same floats.
// Always inlined: a call per 16 pixels passes the twelve vectors through
// memory.
ABSL_ATTRIBUTE_ALWAYS_INLINE inline Replaced16 ReplaceValue16(const uint8_t* bgr,
                                                              const uint8_t* old_value,
                                                              const float* intensity,
                                                              const StretchLanes& lanes) {
  cv::v_uint8x16 b8, g8, r8;
  cv::v_load_deinterleave(bgr, b8, g8, r8);
  cv::v_float32x4 b[4], g[4], r[4], old[4];
  WidenToFloat(b8, b);
  WidenToFloat(g8, g);
  WidenToFloat(r8, r);
  WidenToFloat(cv::v_load(old_value), old);
  Replaced16 out;
  for (int j = 0; j < 4; ++j) {
    const cv::v_float32x4 new_value =
        cv::v_min(cv::v_max(cv::v_muladd(cv::v_load(intensity + 4 * j), lanes.scale, lanes.shift),
                            lanes.zero),
                  lanes.one);
    const cv::v_float32x4 factor = new_value / cv::v_max(old[j], lanes.one);
    const cv::v_float32x4 black = old[j] == lanes.zero;
    out.b[j] = cv::v_select(black, new_value, cv::v_min(b[j] * factor, new_value));
    out.g[j] = cv::v_select(black, new_value, cv::v_min(g[j] * factor, new_value));
    out.r[j] = cv::v_select(black, new_value, cv::v_min(r[j] * factor, new_value));
  }
  return out;
}

}  // namespace

UnitStretch FitUnitStretch(const cv::Mat& image, float constant_value) {
  CV_Assert(image.type() == CV_32FC1);
  double lo = 0.0;
  double hi = 0.0;
  cv::minMaxLoc(image, &lo, &hi);
  return UnitStretchFor(lo, hi, constant_value);
}

UnitStretch UnitStretchFor(double lowest, double highest, float constant_value) {
  if (!(highest - lowest >= kMinStretchRange)) return UnitStretch{0.0f, constant_value};
  const double scale = 1.0 / (highest - lowest);
  return UnitStretch{static_cast<float>(scale), static_cast<float>(-lowest * scale)};
}

void StretchToUnitRange(cv::Mat& image, float constant_value) {
  const UnitStretch stretch = FitUnitStretch(image, constant_value);
  const StretchLanes lanes(stretch);
  for (int y = 0; y < image.rows; ++y) {
    float* row = image.ptr<float>(y);
    int x = 0;
    for (; x <= image.cols - 4; x += 4) {
      const cv::v_float32x4 v = cv::v_muladd(cv::v_load(row + x), lanes.scale, lanes.shift);
      cv::v_store(row + x, cv::v_min(cv::v_max(v, lanes.zero), lanes.one));
    }
    for (; x < image.cols; ++x) row[x] = StretchedValue(row[x], stretch);
  }
}

cv::Mat ValueChannel(const cv::Mat& bgr) {
  CV_Assert(bgr.type() == CV_8UC3);
  cv::Mat value(bgr.size(), CV_8UC1);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    uint8_t* out = value.ptr<uint8_t>(y);
    int x = 0;
    for (; x <= bgr.cols - kSimdBytes; x += kSimdBytes) {
      cv::v_uint8x16 b, g, r;
      cv::v_load_deinterleave(in + 3 * x, b, g, r);
      cv::v_store(out + x, cv::v_max(b, cv::v_max(g, r)));
    }
    for (; x < bgr.cols; ++x) {
      out[x] = std::max(in[3 * x], std::max(in[3 * x + 1], in[3 * x + 2]));
    }
  }
  return value;
}

cv::Mat ReplaceValue(const cv::Mat& bgr, const cv::Mat& value, const cv::Mat& intensity,
                     UnitStretch stretch) {
  CV_Assert(bgr.type() == CV_8UC3 && value.type() == CV_8UC1 && intensity.type() == CV_32FC1);
  CV_Assert(bgr.size() == value.size() && bgr.size() == intensity.size());
  const StretchLanes lanes(stretch);
  cv::Mat out(bgr.size(), CV_32FC3);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    const uint8_t* v = value.ptr<uint8_t>(y);
    const float* intensity_row = intensity.ptr<float>(y);
    float* o = out.ptr<float>(y);
    int x = 0;
    for (; x <= bgr.cols - kSimdBytes; x += kSimdBytes) {
      const Replaced16 c = ReplaceValue16(in + 3 * x, v + x, intensity_row + x, lanes);
      for (int j = 0; j < 4; ++j) {
        cv::v_store_interleave(o + 3 * (x + 4 * j), c.b[j], c.g[j], c.r[j]);
      }
    }
    for (; x < bgr.cols; ++x) {
      const float new_value = StretchedValue(intensity_row[x], stretch);
      for (int c = 0; c < 3; ++c) o[3 * x + c] = ReplacedChannel(in[3 * x + c], v[x], new_value);
    }
  }
  return out;
}

void ReplaceValuePlanesRow(const uint8_t* in, const uint8_t* v, const float* intensity_row,
                           UnitStretch stretch, int n, float* grey, uint8_t* colour8) {
  // cv::cvtColor's BGR -> grey weights (ITU-R BT.601).
  constexpr float kBlue = 0.114f, kGreen = 0.587f, kRed = 0.299f;
  const cv::v_float32x4 blue = cv::v_setall_f32(kBlue), green = cv::v_setall_f32(kGreen),
                        red = cv::v_setall_f32(kRed), full = cv::v_setall_f32(255.0f);
  const StretchLanes lanes(stretch);
  // One channel of 16 pixels, as four float vectors, to bytes rounded to
  // nearest (even) like convertTo; values are in [0, 255].
  const auto to_bytes = [](const cv::v_int32x4 rounded[4]) {
    return cv::v_pack_u(cv::v_pack(rounded[0], rounded[1]), cv::v_pack(rounded[2], rounded[3]));
  };
  int x = 0;
  for (; x <= n - kSimdBytes; x += kSimdBytes) {
    // The channels exactly as ReplaceValue computes them.
    const Replaced16 c = ReplaceValue16(in + 3 * x, v + x, intensity_row + x, lanes);
    cv::v_int32x4 rb[4], rg[4], rr[4];
    for (int j = 0; j < 4; ++j) {
      cv::v_store(grey + x + 4 * j,
                  cv::v_muladd(c.r[j], red, cv::v_muladd(c.g[j], green, c.b[j] * blue)));
      rb[j] = cv::v_round(c.b[j] * full);
      rg[j] = cv::v_round(c.g[j] * full);
      rr[j] = cv::v_round(c.r[j] * full);
    }
    cv::v_store_interleave(colour8 + 3 * x, to_bytes(rb), to_bytes(rg), to_bytes(rr));
  }
  for (; x < n; ++x) {
    const float new_value = StretchedValue(intensity_row[x], stretch);
    float channel[3];
    for (int c = 0; c < 3; ++c) {
      channel[c] = ReplacedChannel(in[3 * x + c], v[x], new_value);
      colour8[3 * x + c] = cv::saturate_cast<uint8_t>(channel[c] * 255.0f);
    }
    grey[x] = channel[2] * kRed + (channel[1] * kGreen + channel[0] * kBlue);
  }
}

void ReplaceValuePlanes(const cv::Mat& bgr, const ValueReplacement& replacement,
                        IlluminatedPlanes* out) {
  const cv::Mat& value = replacement.value;
  const cv::Mat& intensity = replacement.intensity;
  CV_Assert(bgr.type() == CV_8UC3 && value.type() == CV_8UC1 && intensity.type() == CV_32FC1);
  CV_Assert(bgr.size() == value.size() && bgr.size() == intensity.size());
  out->grey.create(bgr.size(), CV_32FC1);
  out->colour8.create(bgr.size(), CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y) {
    ReplaceValuePlanesRow(bgr.ptr<uint8_t>(y), value.ptr<uint8_t>(y), intensity.ptr<float>(y),
                          replacement.stretch, bgr.cols, out->grey.ptr<float>(y),
                          out->colour8.ptr<uint8_t>(y));
  }
}

cv::Mat ApplyNone(const cv::Mat& bgr) {
  cv::Mat out;
  bgr.convertTo(out, CV_32F, 1.0 / 255.0);
  return out;
}

}  // namespace topos::illumination_internal
