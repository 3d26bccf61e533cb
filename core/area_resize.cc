// The arithmetic below must stay as OpenCV's (core/area_resize.h): a
// product and a sum are separate roundings, so this file is compiled with
// -ffp-contract=off (CMakeLists.txt), which keeps the compiler from fusing
// them under -march=native.
#include "core/area_resize.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <vector>

#include "opencv2/core/hal/intrin.hpp"
#include "opencv2/imgproc.hpp"

namespace topos {
namespace {

constexpr int kLanes = 4;  // floats per 128-bit vector

// The source samples and weights of each output position along one axis,
// in the order OpenCV adds them (its computeResizeAreaTab): a partial first
// sample, the whole ones, a partial last one, each weighted by its coverage
// over the cell width.
struct AxisTaps {
  std::vector<int> begin;  // output i uses samples [begin[i], begin[i + 1])
  std::vector<int> source;
  std::vector<float> weight;

  int count(int i) const { return begin[i + 1] - begin[i]; }
};

AxisTaps ComputeTaps(int source_size, int output_size, double scale) {
  AxisTaps taps;
  taps.begin.push_back(0);
  const auto add = [&](int source, float weight) {
    taps.source.push_back(source);
    taps.weight.push_back(weight);
  };
  for (int d = 0; d < output_size; ++d) {
    const double first = d * scale;
    const double last = first + scale;
    const double cell = std::min(scale, source_size - first);
    int s1 = static_cast<int>(std::ceil(first));
    int s2 = static_cast<int>(std::floor(last));
    s2 = std::min(s2, source_size - 1);
    s1 = std::min(s1, s2);
    if (s1 - first > 1e-3) add(s1 - 1, static_cast<float>((s1 - first) / cell));
    for (int s = s1; s < s2; ++s) add(s, static_cast<float>(1.0 / cell));
    if (last - s2 > 1e-3) {
      add(s2, static_cast<float>(std::min(std::min(last - s2, 1.0), cell) / cell));
    }
    taps.begin.push_back(static_cast<int>(taps.source.size()));
  }
  return taps;
}

// The horizontal taps of every output value of a row (output x, channel c
// at x * channels + c) as `width` tap planes: plane j holds every value's
// j-th source index and weight. Values with fewer taps are padded with
// weight 0 on their last source, which adds an exact +0.
struct RowTaps {
  int width = 0;  // taps per value, the most any value has
  int values = 0;
  std::vector<int> source;    // width x values
  std::vector<float> weight;  // width x values
};

RowTaps ComputeRowTaps(const AxisTaps& axis, int output_size, int channels) {
  RowTaps taps;
  for (int d = 0; d < output_size; ++d) taps.width = std::max(taps.width, axis.count(d));
  taps.values = output_size * channels;
  // Vector loads may read up to kLanes - 1 values past the end.
  const size_t plane = static_cast<size_t>(taps.values + kLanes);
  taps.source.assign(plane * taps.width, 0);
  taps.weight.assign(plane * taps.width, 0.0f);
  for (int d = 0; d < output_size; ++d) {
    for (int c = 0; c < channels; ++c) {
      const int value = d * channels + c;
      for (int j = 0; j < taps.width; ++j) {
        const int k = axis.begin[d] + std::min(j, axis.count(d) - 1);
        taps.source[j * plane + value] = axis.source[k] * channels + c;
        taps.weight[j * plane + value] = j < axis.count(d) ? axis.weight[k] : 0.0f;
      }
    }
  }
  return taps;
}

// out[v] = sum_j row[source_j(v)] * weight_j(v), left to right.
void HorizontalPass(const float* row, const RowTaps& taps, float* out) {
  const size_t plane = static_cast<size_t>(taps.values + kLanes);
  int v = 0;
  for (; v + kLanes <= taps.values; v += kLanes) {
    cv::v_float32x4 sum = cv::v_lut(row, cv::v_load(taps.source.data() + v)) *
                          cv::v_load(taps.weight.data() + v);
    for (int j = 1; j < taps.width; ++j) {
      sum = sum + cv::v_lut(row, cv::v_load(taps.source.data() + j * plane + v)) *
                      cv::v_load(taps.weight.data() + j * plane + v);
    }
    cv::v_store(out + v, sum);
  }
  for (; v < taps.values; ++v) {
    float sum = row[taps.source[v]] * taps.weight[v];
    for (int j = 1; j < taps.width; ++j) {
      sum = sum + row[taps.source[j * plane + v]] * taps.weight[j * plane + v];
    }
    out[v] = sum;
  }
}

// The same for three interleaved channels, one pixel per vector: lanes 0-2
// are its channels (the fourth lane computes a neighbour's value and is
// overwritten by the next store), so each value still sums its taps in
// order. `row` and `out` have one float of slack at the end.
void HorizontalPass3(const float* row, const AxisTaps& axis, int output_size, float* out) {
  for (int d = 0; d < output_size; ++d) {
    int k = axis.begin[d];
    cv::v_float32x4 sum =
        cv::v_load(row + 3 * axis.source[k]) * cv::v_setall_f32(axis.weight[k]);
    for (++k; k < axis.begin[d + 1]; ++k) {
      sum = sum + cv::v_load(row + 3 * axis.source[k]) * cv::v_setall_f32(axis.weight[k]);
    }
    cv::v_store(out + 3 * d, sum);
  }
}

// Source row `y` as floats (8-bit values widened exactly).
const float* RowAsFloat(const cv::Mat& src, int y, std::vector<float>& buffer) {
  if (src.depth() == CV_32F) return src.ptr<float>(y);
  const int n = src.cols * src.channels();
  const uint8_t* in = src.ptr<uint8_t>(y);
  float* out = buffer.data();
  int x = 0;
  for (; x + 2 * kLanes <= n; x += 2 * kLanes) {
    // Eight bytes at a time, stored as they are widened (widening sixteen
    // into an array let GCC merge the stores through the stack).
    const cv::v_uint16x8 wide = cv::v_load_expand(in + x);
    cv::v_uint32x4 low, high;
    cv::v_expand(wide, low, high);
    cv::v_store(out + x, cv::v_cvt_f32(cv::v_reinterpret_as_s32(low)));
    cv::v_store(out + x + kLanes, cv::v_cvt_f32(cv::v_reinterpret_as_s32(high)));
  }
  for (; x < n; ++x) out[x] = in[x];
  return out;
}

void StoreRow(const float* sum, int n, cv::Mat& dst, int y) {
  if (dst.depth() == CV_32F) {
    std::copy(sum, sum + n, dst.ptr<float>(y));
    return;
  }
  uint8_t* out = dst.ptr<uint8_t>(y);
  int x = 0;
  for (; x + 4 * kLanes <= n; x += 4 * kLanes) {
    const cv::v_int32x4 r0 = cv::v_round(cv::v_load(sum + x));
    const cv::v_int32x4 r1 = cv::v_round(cv::v_load(sum + x + kLanes));
    const cv::v_int32x4 r2 = cv::v_round(cv::v_load(sum + x + 2 * kLanes));
    const cv::v_int32x4 r3 = cv::v_round(cv::v_load(sum + x + 3 * kLanes));
    cv::v_store(out + x, cv::v_pack_u(cv::v_pack(r0, r1), cv::v_pack(r2, r3)));
  }
  for (; x < n; ++x) out[x] = cv::saturate_cast<uint8_t>(sum[x]);
}

void ResizeAreaGeneral(const cv::Mat& src, cv::Size size, double scale_x, double scale_y,
                       cv::Mat& dst) {
  const int channels = src.channels();
  const AxisTaps rows = ComputeTaps(src.rows, size.height, scale_y);
  const AxisTaps columns = ComputeTaps(src.cols, size.width, scale_x);
  const RowTaps planes = channels == 1 ? ComputeRowTaps(columns, size.width, 1) : RowTaps();
  const int n = size.width * channels;
  // One float of slack for HorizontalPass3's fourth lane.
  std::vector<float> widened(static_cast<size_t>(src.cols) * channels + 1, 0.0f);
  std::vector<float> row_sum(n + 1), sum(n);
  int cached_row = -1;
  for (int dy = 0; dy < size.height; ++dy) {
    for (int k = rows.begin[dy]; k < rows.begin[dy + 1]; ++k) {
      // A source row shared by two output rows is summed once.
      if (rows.source[k] != cached_row) {
        cached_row = rows.source[k];
        const float* row = RowAsFloat(src, cached_row, widened);
        if (channels == 1) {
          HorizontalPass(row, planes, row_sum.data());
        } else {
          HorizontalPass3(row, columns, size.width, row_sum.data());
        }
      }
      const cv::v_float32x4 beta = cv::v_setall_f32(rows.weight[k]);
      const bool first = k == rows.begin[dy];
      int x = 0;
      for (; x + kLanes <= n; x += kLanes) {
        const cv::v_float32x4 term = beta * cv::v_load(row_sum.data() + x);
        cv::v_store(sum.data() + x, first ? term : cv::v_load(sum.data() + x) + term);
      }
      for (; x < n; ++x) {
        const float term = rows.weight[k] * row_sum[x];
        sum[x] = first ? term : sum[x] + term;
      }
    }
    StoreRow(sum.data(), n, dst, dy);
  }
}

}  // namespace

void ResizeArea(const cv::Mat& src, cv::Size size, cv::Mat& dst) {
  CV_Assert(!src.empty() && size.width > 0 && size.height > 0);
  // The scales as cv::resize derives them from the sizes.
  const double scale_x = 1.0 / (static_cast<double>(size.width) / src.cols);
  const double scale_y = 1.0 / (static_cast<double>(size.height) / src.rows);
  const bool integer_scales = std::abs(scale_x - std::lround(scale_x)) < DBL_EPSILON &&
                              std::abs(scale_y - std::lround(scale_y)) < DBL_EPSILON;
  const int type = src.type();
  if (scale_x < 1.0 || scale_y < 1.0 || integer_scales ||
      (type != CV_8UC1 && type != CV_8UC3 && type != CV_32FC1)) {
    cv::resize(src, dst, size, 0, 0, cv::INTER_AREA);
    return;
  }
  dst.create(size, type);
  ResizeAreaGeneral(src, size, scale_x, scale_y, dst);
}

}  // namespace topos
