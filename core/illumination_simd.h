// Small SIMD helpers for the illumination hot loops, on OpenCV's universal
// intrinsics (128-bit lanes, which every x86-64 and ARM64 build has). The
// project builds at -O2, where GCC does not auto-vectorise loops of unknown
// trip count, so the loops that touch every pixel are written with these.
//
// Header-only, stateless, thread-safe.
#ifndef TOPOS_CORE_ILLUMINATION_SIMD_H_
#define TOPOS_CORE_ILLUMINATION_SIMD_H_

#include "opencv2/core/hal/intrin.hpp"

namespace topos::illumination_internal {

// Pixels handled per vector step by loops that start from 16 bytes.
inline constexpr int kSimdBytes = 16;

// Widens 16 bytes to four float vectors (bytes 0-3, 4-7, 8-11, 12-15).
inline void WidenToFloat(const cv::v_uint8x16& bytes, cv::v_float32x4 out[4]) {
  cv::v_uint16x8 low, high;
  cv::v_expand(bytes, low, high);
  cv::v_uint32x4 q0, q1, q2, q3;
  cv::v_expand(low, q0, q1);
  cv::v_expand(high, q2, q3);
  out[0] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q0));
  out[1] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q1));
  out[2] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q2));
  out[3] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q3));
}

// Widens 16 bytes to four int32 vectors.
inline void WidenToInt(const cv::v_uint8x16& bytes, cv::v_int32x4 out[4]) {
  cv::v_uint16x8 low, high;
  cv::v_expand(bytes, low, high);
  cv::v_uint32x4 q0, q1, q2, q3;
  cv::v_expand(low, q0, q1);
  cv::v_expand(high, q2, q3);
  out[0] = cv::v_reinterpret_as_s32(q0);
  out[1] = cv::v_reinterpret_as_s32(q1);
  out[2] = cv::v_reinterpret_as_s32(q2);
  out[3] = cv::v_reinterpret_as_s32(q3);
}

}  // namespace topos::illumination_internal

#endif  // TOPOS_CORE_ILLUMINATION_SIMD_H_
