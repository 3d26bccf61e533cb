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

cv::Mat GammaDctIntensity(const cv::Mat& value, const IlluminationOptions& options) {
  CV_Assert(value.type() == CV_8UC1);
  const int n1 = value.rows;
  const int n2 = value.cols;
  std::array<float, 256> gamma_table{};
  for (int v = 0; v < 256; ++v) {
    gamma_table[v] = static_cast<float>(std::pow(v / 255.0, options.gdct_gamma));
  }
  cv::Mat out(value.size(), CV_32FC1);
  for (int y = 0; y < n1; ++y) {
    const uint8_t* in = value.ptr<uint8_t>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < n2; ++x) o[x] = gamma_table[in[x]];
  }

  // The damped frequencies, grouped by column frequency k2.
  const std::vector<cv::Point> low = ZigZagLowFrequencies(n1, n2, options.gdct_low_frequencies);
  std::map<int, std::vector<int>> rows_by_column;  // k2 -> its k1s
  for (const cv::Point& k : low) rows_by_column[k.x].push_back(k.y);
  const int groups = static_cast<int>(rows_by_column.size());
  std::vector<int> column_frequency;
  std::vector<std::vector<float>> column_basis;
  for (const auto& [k2, unused] : rows_by_column) {
    column_frequency.push_back(k2);
    column_basis.push_back(DctBasis(n2, k2));
  }

  // P[g][u1] = sum_u2 c_k2(u2) V(u1, u2) for each group g (column
  // frequency), and the plain row sums for the mean.
  std::vector<std::vector<double>> projection(groups, std::vector<double>(n1));
  double sum = 0.0;
  for (int y = 0; y < n1; ++y) {
    const float* row = out.ptr<float>(y);
    sum += RowDot(row, nullptr, n2);
    for (int g = 0; g < groups; ++g) projection[g][y] = RowDot(row, column_basis[g].data(), n2);
  }
  const double mean = sum / (static_cast<double>(n1) * n2);

  // G[g][u1] = sum over the group's k1 of (s - 1) A(k1, k2) c_k1(u1).
  const double damping = options.gdct_low_frequency_scale - 1.0;
  std::vector<std::vector<float>> change(groups, std::vector<float>(n1, 0.0f));
  for (int g = 0; g < groups; ++g) {
    for (int k1 : rows_by_column[column_frequency[g]]) {
      const std::vector<float> c1 = DctBasis(n1, k1);
      double coefficient = 0.0;
      for (int y = 0; y < n1; ++y) coefficient += c1[y] * projection[g][y];
      const double weight = damping * coefficient;
      for (int y = 0; y < n1; ++y) change[g][y] += static_cast<float>(weight * c1[y]);
    }
  }

  // Reconstruct: new DC (the mean becomes mean^gamma) plus the damped bands.
  const float dc_shift = static_cast<float>(std::pow(options.gdct_mean, options.gdct_gamma) - mean);
  for (int y = 0; y < n1; ++y) {
    float* o = out.ptr<float>(y);
    int x = 0;
    const cv::v_float32x4 shift = cv::v_setall_f32(dc_shift);
    for (; x <= n2 - 4; x += 4) cv::v_store(o + x, cv::v_load(o + x) + shift);
    for (; x < n2; ++x) o[x] += dc_shift;
    for (int g = 0; g < groups; ++g) {
      const float weight = change[g][y];
      const float* c = column_basis[g].data();
      const cv::v_float32x4 vw = cv::v_setall_f32(weight);
      x = 0;
      for (; x <= n2 - 4; x += 4) {
        cv::v_store(o + x, cv::v_muladd(vw, cv::v_load(c + x), cv::v_load(o + x)));
      }
      for (; x < n2; ++x) o[x] += weight * c[x];
    }
  }
  return out;
}

cv::Mat ApplyGammaDct(const cv::Mat& bgr, const IlluminationOptions& options) {
  const cv::Mat value = ValueChannel(bgr);
  const cv::Mat intensity = GammaDctIntensity(value, options);
  // A flat image keeps its (new) mean rather than turning black.
  const float flat =
      std::clamp(static_cast<float>(std::pow(options.gdct_mean, options.gdct_gamma)), 0.0f, 1.0f);
  return ReplaceValue(bgr, value, intensity, FitUnitStretch(intensity, flat));
}

}  // namespace topos::illumination_internal
