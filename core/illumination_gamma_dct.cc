// Gamma-normalised DCT (thesis §2.4): V^gamma with its lowest DCT frequencies
// damped and its mean set to mean^gamma, stretched, under the original hue and
// saturation.
//
// Only DC and N_T low frequencies change, so
//   idct(modify(dct(V))) = V + (mean'^gamma - mean) + sum_k (s - 1) A_k b_k,
// with b_k(u1, u2) = c_k1(u1) c_k2(u2) the orthonormal DCT-II basis images and
// A_k = <V, b_k> the coefficients. Both the projections and the reconstruction
// are separable: for each distinct column frequency k2, one dot product per
// row gives P_k2(u1) = sum_u2 c_k2(u2) V(u1, u2), and one multiply-add per
// pixel puts the change back. For N_T = 5 that is 3 + 3 operations per pixel
// and works for any N1 x N2 (the basis is defined for every length), whereas
// cv::dct needs even sizes and costs a full transform.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <vector>

#include "core/illumination_internal.h"
#include "core/illumination_simd.h"

namespace topos::illumination_internal {
namespace {

// Orthonormal DCT-II basis vector of frequency k for length n:
// c_k(u) = sqrt(a_k / n) cos(pi / n (u + 1/2) k), a_0 = 1, a_k = 2.
std::vector<float> DctBasis(int n, int k) {
  std::vector<float> c(n);
  const double norm = std::sqrt((k == 0 ? 1.0 : 2.0) / n);
  for (int u = 0; u < n; ++u) {
    c[u] = static_cast<float>(norm * std::cos(std::numbers::pi / n * (u + 0.5) * k));
  }
  return c;
}

// sum_x row[x] * basis[x] (or the plain sum when basis is null), with four
// float lanes; a row is short enough that float partial sums lose nothing
// that matters against the 1e-5 the tests ask.
double RowDot(const float* row, const float* basis, int n) {
  cv::v_float32x4 acc = cv::v_setzero_f32();
  int x = 0;
  if (basis == nullptr) {
    for (; x <= n - 4; x += 4) acc += cv::v_load(row + x);
  } else {
    for (; x <= n - 4; x += 4) acc = cv::v_muladd(cv::v_load(row + x), cv::v_load(basis + x), acc);
  }
  double dot = cv::v_reduce_sum(acc);
  for (; x < n; ++x) dot += basis == nullptr ? row[x] : row[x] * basis[x];
  return dot;
}

}  // namespace

std::vector<cv::Point> ZigZagLowFrequencies(int n_rows, int n_cols, int count) {
  std::vector<cv::Point> out;
  const int64_t available = static_cast<int64_t>(n_rows) * n_cols - 1;
  const int64_t wanted = std::min<int64_t>(count, available);
  if (wanted <= 0) return out;
  out.reserve(static_cast<size_t>(wanted));
  // JPEG order: anti-diagonal s = row + col; odd diagonals run from the top
  // right down to the bottom left (row increasing), even ones the other way.
  for (int s = 1; static_cast<int64_t>(out.size()) < wanted; ++s) {
    for (int i = 0; i <= s && static_cast<int64_t>(out.size()) < wanted; ++i) {
      const int row = (s % 2 == 1) ? i : s - i;
      const int col = s - row;
      if (row < n_rows && col < n_cols) out.emplace_back(col, row);
    }
  }
  return out;
}

namespace {

// The gamma-DCT intensity as a model: V^gamma of each pixel, the DC shift,
// and the damped bands sum_g change[g](u1) c_g(u2), so a row of it can be
// made where it is used instead of storing the whole image.
struct GammaDctModel {
  std::array<float, 256> gamma_table{};
  float dc_shift = 0.0f;
  std::vector<std::vector<float>> column_basis;  // per group, n2 values
  std::vector<std::vector<float>> change;        // per group, n1 values

  // Intensity of row y from its 8-bit values, into out[0..n2): one pass,
  // each value V^gamma + dc_shift + the bands, added in that order.
  void Row(int y, const uint8_t* value, int n2, float* out) const {
    const cv::v_float32x4 shift = cv::v_setall_f32(dc_shift);
    const int groups = static_cast<int>(change.size());
    int x = 0;
    for (; x <= n2 - 4; x += 4) {
      cv::v_float32x4 v(gamma_table[value[x]], gamma_table[value[x + 1]],
                        gamma_table[value[x + 2]], gamma_table[value[x + 3]]);
      v = v + shift;
      for (int g = 0; g < groups; ++g) {
        v = cv::v_muladd(cv::v_setall_f32(change[g][y]), cv::v_load(column_basis[g].data() + x),
                         v);
      }
      cv::v_store(out + x, v);
    }
    for (; x < n2; ++x) {
      float v = gamma_table[value[x]] + dc_shift;
      for (int g = 0; g < groups; ++g) v += change[g][y] * column_basis[g][x];
      out[x] = v;
    }
  }
};

// One pass over the rows: V^gamma into a row buffer and, while it is in L1,
// its plain sum (for the mean) and P[g][u1] = sum_u2 c_k2(u2) V(u1, u2) for
// each group g (column frequency); then the coefficients and the change.
// The constant basis (k2 = 0) needs no dot product of its own: its
// projection is the row sum over sqrt(n2).
GammaDctModel FitGammaDct(const cv::Mat& value, const IlluminationOptions& options) {
  CV_Assert(value.type() == CV_8UC1);
  const int n1 = value.rows;
  const int n2 = value.cols;
  GammaDctModel model;
  for (int v = 0; v < 256; ++v) {
    model.gamma_table[v] = static_cast<float>(std::pow(v / 255.0, options.gdct_gamma));
  }

  // The damped frequencies, grouped by column frequency k2.
  const std::vector<cv::Point> low = ZigZagLowFrequencies(n1, n2, options.gdct_low_frequencies);
  std::map<int, std::vector<int>> rows_by_column;  // k2 -> its k1s
  for (const cv::Point& k : low) rows_by_column[k.x].push_back(k.y);
  const int groups = static_cast<int>(rows_by_column.size());
  std::vector<int> column_frequency;
  for (const auto& [k2, unused] : rows_by_column) {
    column_frequency.push_back(k2);
    model.column_basis.push_back(DctBasis(n2, k2));
  }

  std::vector<std::vector<double>> projection(groups, std::vector<double>(n1));
  const double constant_basis = 1.0 / std::sqrt(static_cast<double>(n2));
  thread_local std::vector<float> row;
  row.resize(n2);
  double sum = 0.0;
  for (int y = 0; y < n1; ++y) {
    const uint8_t* in = value.ptr<uint8_t>(y);
    for (int x = 0; x < n2; ++x) row[x] = model.gamma_table[in[x]];
    const double row_sum = RowDot(row.data(), nullptr, n2);
    sum += row_sum;
    for (int g = 0; g < groups; ++g) {
      projection[g][y] = column_frequency[g] == 0
                             ? row_sum * constant_basis
                             : RowDot(row.data(), model.column_basis[g].data(), n2);
    }
  }
  const double mean = sum / (static_cast<double>(n1) * n2);

  // change[g][u1] = sum over the group's k1 of (s - 1) A(k1, k2) c_k1(u1).
  const double damping = options.gdct_low_frequency_scale - 1.0;
  model.change.assign(groups, std::vector<float>(n1, 0.0f));
  for (int g = 0; g < groups; ++g) {
    for (int k1 : rows_by_column[column_frequency[g]]) {
      const std::vector<float> c1 = DctBasis(n1, k1);
      double coefficient = 0.0;
      for (int y = 0; y < n1; ++y) coefficient += c1[y] * projection[g][y];
      const double weight = damping * coefficient;
      for (int y = 0; y < n1; ++y) model.change[g][y] += static_cast<float>(weight * c1[y]);
    }
  }
  // The mean becomes mean^gamma.
  model.dc_shift = static_cast<float>(std::pow(options.gdct_mean, options.gdct_gamma) - mean);
  return model;
}

// Folds row[0..n) into the running minimum and maximum.
void MinMaxOfRow(const float* row, int n, cv::v_float32x4& low, cv::v_float32x4& high,
                 float& lowest, float& highest) {
  int x = 0;
  for (; x <= n - 4; x += 4) {
    const cv::v_float32x4 v = cv::v_load(row + x);
    low = cv::v_min(low, v);
    high = cv::v_max(high, v);
  }
  for (; x < n; ++x) {
    lowest = std::min(lowest, row[x]);
    highest = std::max(highest, row[x]);
  }
}

// The stretch of the gamma-DCT output: its minimum and maximum, from rows
// made one at a time. A flat image keeps its (new) mean rather than
// turning black.
UnitStretch StretchOf(const GammaDctModel& model, const cv::Mat& value,
                      const IlluminationOptions& options, cv::Mat* keep) {
  thread_local std::vector<float> buffer;
  buffer.resize(value.cols);
  cv::v_float32x4 low = cv::v_setall_f32(std::numeric_limits<float>::max());
  cv::v_float32x4 high = cv::v_setall_f32(std::numeric_limits<float>::lowest());
  float lowest = std::numeric_limits<float>::max();
  float highest = std::numeric_limits<float>::lowest();
  for (int y = 0; y < value.rows; ++y) {
    float* row = keep != nullptr ? keep->ptr<float>(y) : buffer.data();
    model.Row(y, value.ptr<uint8_t>(y), value.cols, row);
    MinMaxOfRow(row, value.cols, low, high, lowest, highest);
  }
  lowest = std::min(lowest, cv::v_reduce_min(low));
  highest = std::max(highest, cv::v_reduce_max(high));
  const float flat =
      std::clamp(static_cast<float>(std::pow(options.gdct_mean, options.gdct_gamma)), 0.0f, 1.0f);
  return UnitStretchFor(lowest, highest, flat);
}

}  // namespace

cv::Mat GammaDctIntensity(const cv::Mat& value, const IlluminationOptions& options) {
  const GammaDctModel model = FitGammaDct(value, options);
  cv::Mat out(value.size(), CV_32FC1);
  for (int y = 0; y < value.rows; ++y) {
    model.Row(y, value.ptr<uint8_t>(y), value.cols, out.ptr<float>(y));
  }
  return out;
}

ValueReplacement GammaDctValue(const cv::Mat& bgr, const IlluminationOptions& options) {
  ValueReplacement out;
  out.value = ValueChannel(bgr);
  const GammaDctModel model = FitGammaDct(out.value, options);
  out.intensity.create(out.value.size(), CV_32FC1);
  out.stretch = StretchOf(model, out.value, options, &out.intensity);
  return out;
}

cv::Mat ApplyGammaDct(const cv::Mat& bgr, const IlluminationOptions& options) {
  const ValueReplacement replacement = GammaDctValue(bgr, options);
  return ReplaceValue(bgr, replacement.value, replacement.intensity, replacement.stretch);
}

}  // namespace topos::illumination_internal
