#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "core/leaf_anchors.h"

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "Eigen/Core"
#include "core/place_tree.h"
#include "core/slink.h"
#include "gtest/gtest.h"

namespace topos {
namespace {

// Points on a smooth random walk (like descriptors along a route) in `dim`
// dimensions, with some exact duplicates and some repeated distances.
std::vector<std::vector<float>> WalkPoints(int count, int dim, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> step(0.0f, 1.0f);
  std::vector<float> base(dim);
  for (int i = 0; i < dim; ++i) base[i] = 10.0f + 3.0f * std::sin(0.05f * i);
  std::vector<std::vector<float>> points;
  std::vector<float> position(4, 0.0f);
  for (int p = 0; p < count; ++p) {
    if (p > 3 && p % 17 == 0) {  // a revisit: an exact copy of an earlier point
      points.push_back(points[p / 3]);
      continue;
    }
    // Occasional long jumps make gaps, so the root height is large sometimes.
    const float scale = (p % 29 == 0) ? 8.0f : 0.3f;
    for (float& c : position) c += scale * step(rng);
    std::vector<float> x(dim);
    for (int i = 0; i < dim; ++i) {
      x[i] = base[i] + position[0] * std::sin(0.031f * i) + position[1] * std::cos(0.017f * i) +
             position[2] * std::sin(0.11f * i + 1.0f) + position[3] * std::cos(0.07f * i) +
             0.05f * step(rng);
    }
    points.push_back(std::move(x));
  }
  return points;
}

// The exhaustive row, exactly as PlaceTree computed it before LeafAnchors:
// one Eigen expression over all columns.
std::vector<double> ExhaustiveRow(const std::vector<float>& flat, int n, int dim,
                                  const std::vector<float>& x) {
  std::vector<double> out(n);
  if (n == 0) return out;
  const Eigen::Map<const Eigen::MatrixXf> leaves(flat.data(), dim, n);
  const Eigen::Map<const Eigen::VectorXf> v(x.data(), dim);
  const Eigen::RowVectorXf squared = (leaves.colwise() - v).colwise().squaredNorm();
  for (int i = 0; i < n; ++i) out[i] = std::sqrt(static_cast<double>(squared[i]));
  return out;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(LeafAnchorsTest, DistanceIsBitIdenticalToTheAllColumnsExpression) {
  for (int dim : {1, 5, 31, 47, 48, 600, 613}) {
    const auto points = WalkPoints(70, dim, 7u + dim);
    LeafAnchors anchors(dim);
    std::vector<float> flat;
    for (const auto& p : points) {
      anchors.Add(p);
      flat.insert(flat.end(), p.begin(), p.end());
    }
    const auto query = WalkPoints(1, dim, 99u)[0];
    const std::vector<double> expected = ExhaustiveRow(flat, anchors.size(), dim, query);
    for (int i = 0; i < anchors.size(); ++i) {
      ASSERT_TRUE(SameBits(anchors.Distance(i, query), expected[i])) << "dim " << dim << " i " << i;
      const auto a = anchors.anchor(i);
      ASSERT_EQ(std::vector<float>(a.begin(), a.end()), points[i]);
    }
  }
}

TEST(LeafAnchorsTest, LowerBoundNeverExceedsTheDistance) {
  const int dim = 600;
  const auto points = WalkPoints(300, dim, 3u);
  LeafAnchors anchors(dim);
  for (const auto& p : points) anchors.Add(p);
  std::mt19937 rng(5);
  std::normal_distribution<float> n(0.0f, 1.0f);
  int tight = 0;
  for (int q = 0; q < 20; ++q) {
    std::vector<float> x = WalkPoints(q + 2, dim, 11u).back();
    if (q % 2 == 1) {
      for (float& v : x) v += 0.5f * n(rng);  // rough, not smooth: the residual term matters
    }
    for (int i = 0; i < anchors.size(); ++i) {
      const double d = anchors.Distance(i, x);
      const double lb = anchors.LowerBound(i, x);
      ASSERT_LE(lb, d * (1.0 + 1e-5) + 1e-4) << "query " << q << " leaf " << i;
      tight += lb >= 0.9 * d ? 1 : 0;
    }
  }
  // The bound is useful on smooth data, not only valid.
  EXPECT_GT(tight, 20 * 300 / 4);
}

// Builds the hierarchy twice, with exhaustive rows and with pruned rows; they
// must be identical to the last bit, and pruning must actually skip leaves.
void ExpectPrunedEqualsExhaustive(const std::vector<std::vector<float>>& points, int dim,
                                  bool expect_pruning) {
  LeafAnchors anchors(dim);
  SlinkHierarchy exhaustive, pruned;
  std::vector<float> flat;
  long exact = 0, total = 0;
  for (const auto& p : points) {
    const std::vector<double> full = ExhaustiveRow(flat, anchors.size(), dim, p);
    std::vector<double> row;
    exact += anchors.SlinkDistanceRow(p, pruned.max_finite_height(), &row);
    total += anchors.size();
    exhaustive.Insert(full);
    pruned.Insert(row);
    anchors.Add(p);
    flat.insert(flat.end(), p.begin(), p.end());
    ASSERT_EQ(pruned.pointer(), exhaustive.pointer()) << "after " << anchors.size();
    for (int i = 0; i < pruned.size(); ++i) {
      ASSERT_TRUE(SameBits(pruned.height()[i], exhaustive.height()[i]))
          << "height " << i << " after " << anchors.size();
    }
  }
  if (expect_pruning) {
    EXPECT_LT(exact, total / 3) << exact << " exact of " << total;
  }
}

TEST(LeafAnchorsTest, PrunedRowsGiveTheExhaustiveHierarchy) {
  ExpectPrunedEqualsExhaustive(WalkPoints(400, 600, 21u), 600, /*expect_pruning=*/false);
  ExpectPrunedEqualsExhaustive(WalkPoints(300, 48, 22u), 48, false);
  ExpectPrunedEqualsExhaustive(WalkPoints(200, 6, 23u), 6, false);
}

TEST(LeafAnchorsTest, DenseMapsArePrunedAndStillExact) {
  // Many places densely covering a 2-D area (the memory benchmark's shape):
  // the root height is small against typical distances, so most are skipped.
  const int dim = 600;
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<std::vector<float>> points;
  for (int p = 0; p < 1000; ++p) {
    const float a = u(rng), b = u(rng);
    std::vector<float> x(dim);
    for (int i = 0; i < dim; ++i) {
      x[i] = 10.0f + 3.0f * std::sin(0.05f * i) +
             3.0f * (a * std::sin(0.031f * i + 0.3f) + b * std::cos(0.017f * i + 1.1f));
    }
    if (p % 50 == 7) x = points[p / 2];  // exact duplicates: zero distances and ties
    points.push_back(std::move(x));
  }
  ExpectPrunedEqualsExhaustive(points, dim, /*expect_pruning=*/true);
}

TEST(LeafAnchorsTest, PlaceTreeAcrossChunksKeepsAnchorsAndRestores) {
  const int dim = 8;
  const auto points = WalkPoints(LeafAnchors::kChunkLeaves + 300, dim, 31u);
  PlaceTree tree(dim);
  std::vector<float> flat;
  for (const auto& p : points) {
    tree.AddLeaf(p);
    flat.insert(flat.end(), p.begin(), p.end());
  }
  for (int i = 0; i < tree.leaf_count(); ++i) {
    const auto a = tree.anchor(i);
    ASSERT_EQ(std::vector<float>(a.begin(), a.end()), points[i]) << i;
  }
  absl::StatusOr<PlaceTree> restored =
      PlaceTree::FromArrays(dim, flat, tree.slink().pointer(), tree.slink().height());
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(restored->slink().max_finite_height(), tree.slink().max_finite_height());
  // Both grow the same way.
  const auto extra = WalkPoints(5, dim, 77u);
  for (const auto& p : extra) EXPECT_EQ(tree.AddLeaf(p), restored->AddLeaf(p));
  EXPECT_EQ(tree.slink().pointer(), restored->slink().pointer());
  EXPECT_EQ(tree.slink().height(), restored->slink().height());
}

}  // namespace
}  // namespace topos
