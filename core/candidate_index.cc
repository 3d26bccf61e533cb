// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/candidate_index.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <numeric>

#include "Eigen/Core"

namespace topos {
namespace {

// SplitMix64: a tiny, fully specified generator, so the projection is the
// same on every platform and library version.
uint64_t SplitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double UniformOpen(uint64_t& state) {
  return (static_cast<double>(SplitMix64(state) >> 11) + 0.5) * 0x1.0p-53;
}

constexpr uint64_t kProjectionSeed = 0x746f706f73u;  // "topos"

}  // namespace

std::vector<double> StandardizeForCorrelation(std::span<const float> x) {
  std::vector<double> z(x.size(), 0.0);
  if (x.empty()) return z;
  double mean = 0.0;
  for (float v : x) mean += v;
  mean /= static_cast<double>(x.size());
  double norm2 = 0.0;
  for (size_t i = 0; i < x.size(); ++i) {
    z[i] = x[i] - mean;
    norm2 += z[i] * z[i];
  }
  if (norm2 <= 0.0) {
    std::fill(z.begin(), z.end(), 0.0);
    return z;
  }
  const double inv = 1.0 / std::sqrt(norm2);
  for (double& v : z) v *= inv;
  return z;
}

double CorrelationOfStandardized(std::span<const double> a, std::span<const double> b) {
  double dot = 0.0;
  for (size_t i = 0; i < a.size(); ++i) dot += a[i] * b[i];
  return dot;
}

CandidateIndex::CandidateIndex(int dimension, int projection_dimension)
    : dimension_(dimension), projection_dimension_(projection_dimension) {
  if (dimension <= 0 || projection_dimension <= 0) {
    std::fprintf(stderr, "CandidateIndex: dimensions %d, %d must be > 0\n", dimension,
                 projection_dimension);
    std::abort();
  }
  projection_.resize(static_cast<size_t>(projection_dimension) * dimension);
  uint64_t state = kProjectionSeed;
  const double scale = 1.0 / std::sqrt(static_cast<double>(projection_dimension));
  for (size_t i = 0; i < projection_.size(); i += 2) {
    // Box–Muller: two independent standard normals per pair of uniforms.
    const double r = std::sqrt(-2.0 * std::log(UniformOpen(state)));
    const double t = 2.0 * M_PI * UniformOpen(state);
    projection_[i] = scale * r * std::cos(t);
    if (i + 1 < projection_.size()) projection_[i + 1] = scale * r * std::sin(t);
  }
}

std::vector<float> CandidateIndex::Project(std::span<const double> standardized) const {
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> p(
      projection_.data(), projection_dimension_, dimension_);
  const Eigen::Map<const Eigen::VectorXd> z(standardized.data(), dimension_);
  const Eigen::VectorXd projected = p * z;
  std::vector<float> out(projection_dimension_);
  for (int i = 0; i < projection_dimension_; ++i) out[i] = static_cast<float>(projected[i]);
  return out;
}

void CandidateIndex::Add(std::span<const float> mean) {
  const std::vector<float> p = Project(StandardizeForCorrelation(mean));
  projected_.insert(projected_.end(), p.begin(), p.end());
  ++size_;
}

void CandidateIndex::Update(int leaf, std::span<const float> mean) {
  const std::vector<float> p = Project(StandardizeForCorrelation(mean));
  std::copy(p.begin(), p.end(),
            projected_.begin() + static_cast<size_t>(leaf) * projection_dimension_);
}

std::vector<int> CandidateIndex::Nearest(const std::vector<std::vector<double>>& queries,
                                         std::span<const double> weights, int count) const {
  std::vector<int> order;
  if (size_ == 0 || count <= 0) return order;
  const Eigen::Map<const Eigen::MatrixXf> leaves(projected_.data(), projection_dimension_, size_);
  Eigen::RowVectorXf score = Eigen::RowVectorXf::Zero(size_);
  for (size_t j = 0; j < queries.size(); ++j) {
    const std::vector<float> q = Project(queries[j]);
    const Eigen::Map<const Eigen::VectorXf> qv(q.data(), projection_dimension_);
    score += static_cast<float>(weights[j]) * (leaves.colwise() - qv).colwise().squaredNorm();
  }
  order.resize(size_);
  std::iota(order.begin(), order.end(), 0);
  const int kept = std::min(count, size_);
  std::partial_sort(order.begin(), order.begin() + kept, order.end(), [&score](int a, int b) {
    return score[a] < score[b] || (score[a] == score[b] && a < b);
  });
  order.resize(kept);
  return order;
}

size_t CandidateIndex::MemoryBytes() const {
  return projection_.capacity() * sizeof(double) + projected_.capacity() * sizeof(float);
}

}  // namespace topos
