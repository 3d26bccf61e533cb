// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises with -march=native; the warning is not about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/leaf_anchors.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "Eigen/Core"

namespace topos {
namespace {

// Rounding margin of the skip test. The exact distance is a float sum of d
// squared differences (relative error below d·2^-24 ≈ 3.6e-5 on the square for
// d = 600, so below 2e-5 on the distance) and the bound is a float sum of 48
// squares of differences of rounded floats; a point is skipped only if its
// bound, shrunk by these relative margins and by an absolute margin for the
// rounding of the stored sketch values, still exceeds T by kRelativeMargin.
constexpr double kRelativeMargin = 1e-4;
constexpr double kBoundRelativeMargin = 1e-5;
constexpr double kFloatEpsilon = 0x1.0p-24;

using SketchVector = Eigen::Matrix<float, LeafAnchors::kSketchSize, 1>;

// Appends one row to a chunk whose capacity doubles, capped at kChunkLeaves rows.
void AppendToChunk(std::span<const float> row, int row_size, std::vector<float>* chunk) {
  if (chunk->size() + row_size > chunk->capacity()) {
    const size_t full = static_cast<size_t>(LeafAnchors::kChunkLeaves) * row_size;
    chunk->reserve(std::min(full, std::max(2 * chunk->capacity(), size_t{4} * row_size)));
  }
  chunk->insert(chunk->end(), row.begin(), row.end());
}

}  // namespace

LeafAnchors::LeafAnchors(int dimension) : dimension_(dimension) {
  if (dimension <= 0) {
    std::fprintf(stderr, "LeafAnchors: dimension %d must be > 0\n", dimension);
    std::abort();
  }
  const int blocks = std::min(kSketchBlocks, dimension);
  block_start_.resize(blocks + 1);
  for (int j = 0; j <= blocks; ++j) {
    block_start_[j] = static_cast<int>(static_cast<long>(j) * dimension / blocks);
  }
}

LeafAnchors::Sketch LeafAnchors::SketchOf(std::span<const float> x) const {
  Sketch s(kSketchSize, 0.0f);
  const int blocks = static_cast<int>(block_start_.size()) - 1;
  double residual2 = 0.0;
  for (int j = 0; j < blocks; ++j) {
    const int begin = block_start_[j];
    const int end = block_start_[j + 1];
    double sum = 0.0;
    for (int i = begin; i < end; ++i) sum += x[i];
    const double mean = sum / (end - begin);
    for (int i = begin; i < end; ++i) residual2 += (x[i] - mean) * (x[i] - mean);
    s[j] = static_cast<float>(sum / std::sqrt(static_cast<double>(end - begin)));
  }
  s[kSketchBlocks] = static_cast<float>(std::sqrt(residual2));
  return s;
}

void LeafAnchors::Add(std::span<const float> anchor) {
  if (static_cast<int>(anchor.size()) != dimension_) {
    std::fprintf(stderr, "LeafAnchors::Add: anchor has %zu values, want %d\n", anchor.size(),
                 dimension_);
    std::abort();
  }
  if (size_ % kChunkLeaves == 0) {
    rows_.emplace_back();
    sketches_.emplace_back();
  }
  AppendToChunk(anchor, dimension_, &rows_.back());
  const Sketch s = SketchOf(anchor);
  AppendToChunk(s, kSketchSize, &sketches_.back());
  for (float v : s) max_abs_sketch_ = std::max(max_abs_sketch_, std::fabs(v));
  ++size_;
}

std::span<const float> LeafAnchors::anchor(int leaf) const {
  const std::vector<float>& chunk = rows_[leaf / kChunkLeaves];
  return std::span<const float>(chunk).subspan(
      static_cast<size_t>(leaf % kChunkLeaves) * dimension_, dimension_);
}

const float* LeafAnchors::SketchRow(int leaf) const {
  return sketches_[leaf / kChunkLeaves].data() +
         static_cast<size_t>(leaf % kChunkLeaves) * kSketchSize;
}

double LeafAnchors::Distance(int leaf, std::span<const float> x) const {
  // The very expression PlaceTree used over all leaves at once, on a
  // one-column map: Eigen evaluates a colwise squaredNorm of a colwise
  // difference as a sequential float sum down the column whatever the column
  // count or address, so each distance keeps its old bits (and the old
  // heights, tree and ToProto bytes stay the same).
  const Eigen::Map<const Eigen::MatrixXf> a(anchor(leaf).data(), dimension_, 1);
  const Eigen::Map<const Eigen::VectorXf> b(x.data(), dimension_);
  const Eigen::Matrix<float, 1, 1> squared = (a.colwise() - b).colwise().squaredNorm();
  return std::sqrt(static_cast<double>(squared[0]));
}

double LeafAnchors::LowerBound(int leaf, std::span<const float> x) const {
  const Sketch s = SketchOf(x);
  const Eigen::Map<const SketchVector> q(s.data());
  const Eigen::Map<const SketchVector> row(SketchRow(leaf));
  return std::sqrt(static_cast<double>((row - q).squaredNorm()));
}

int LeafAnchors::SlinkDistanceRow(std::span<const float> x, double max_finite_height,
                                  std::vector<double>* out) const {
  out->resize(size_);
  if (size_ == 0) return 0;
  const Sketch s = SketchOf(x);
  float max_abs = max_abs_sketch_;
  for (float v : s) max_abs = std::max(max_abs, std::fabs(v));
  const Eigen::Map<const SketchVector> q(s.data());

  // Pass 1: squared lower bounds of every leaf, chunk by chunk.
  int nearest = 0;
  double nearest_bound2 = HUGE_VAL;
  for (size_t c = 0; c < sketches_.size(); ++c) {
    const int base = static_cast<int>(c) * kChunkLeaves;
    const int count = std::min(kChunkLeaves, size_ - base);
    const float* rows = sketches_[c].data();
    double* dst = out->data() + base;
    for (int j = 0; j < count; ++j) {
      const Eigen::Map<const SketchVector> row(rows + static_cast<size_t>(j) * kSketchSize);
      const double bound2 = static_cast<double>((row - q).squaredNorm());
      dst[j] = bound2;
      if (bound2 < nearest_bound2) {
        nearest_bound2 = bound2;
        nearest = base + j;
      }
    }
  }

  // T = max(H, U), U the exact distance of the leaf with the smallest bound.
  const double nearest_distance = Distance(nearest, x);
  const double t = std::max(max_finite_height, nearest_distance);
  const double absolute_margin =
      4.0 * std::sqrt(static_cast<double>(kSketchSize)) * max_abs * kFloatEpsilon;
  const double skip_above =
      (t * (1.0 + kRelativeMargin) + absolute_margin) / (1.0 - kBoundRelativeMargin);
  const double skip_above2 = skip_above * skip_above;

  // Pass 2: exact distances where they can matter, the bound elsewhere.
  int exact = 0;
  for (int i = 0; i < size_; ++i) {
    double& v = (*out)[i];
    if (i != nearest && v > skip_above2 && std::isfinite(v)) {
      v = std::sqrt(v);  // > skip_above > T
    } else {
      v = i == nearest ? nearest_distance : Distance(i, x);
      ++exact;
    }
  }
  return exact;
}

size_t LeafAnchors::MemoryBytes() const {
  size_t bytes = block_start_.capacity() * sizeof(int);
  for (const auto& c : rows_) bytes += sizeof(c) + c.capacity() * sizeof(float);
  for (const auto& c : sketches_) bytes += sizeof(c) + c.capacity() * sizeof(float);
  return bytes;
}

}  // namespace topos
