#include "core/slink.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace topos {
namespace {

using ::testing::ElementsAre;

constexpr double kInf = std::numeric_limits<double>::infinity();

using Matrix = std::vector<std::vector<double>>;

Matrix RandomPointDistances(int n, int dims, std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<std::vector<double>> points(n, std::vector<double>(dims));
  for (auto& p : points) {
    for (double& x : p) x = normal(rng);
  }
  Matrix d(n, std::vector<double>(n, 0.0));
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      double s = 0;
      for (int k = 0; k < dims; ++k)
        s += (points[i][k] - points[j][k]) * (points[i][k] - points[j][k]);
      d[i][j] = std::sqrt(s);
    }
  }
  // Symmetric by construction order: make it exactly symmetric anyway.
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < i; ++j) d[i][j] = d[j][i];
  }
  return d;
}

// Random integer distances produce many ties, the hard case for the pointer
// representation's tie handling.
Matrix RandomTiedDistances(int n, std::mt19937& rng) {
  std::uniform_int_distribution<int> value(0, 4);
  Matrix d(n, std::vector<double>(n, 0.0));
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < i; ++j) d[i][j] = d[j][i] = value(rng);
  }
  return d;
}

SlinkHierarchy Build(const Matrix& d, const std::vector<int>& order) {
  SlinkHierarchy h;
  for (size_t k = 0; k < order.size(); ++k) {
    std::vector<double> row(k);
    for (size_t j = 0; j < k; ++j) row[j] = d[order[k]][order[j]];
    h.Insert(row);
  }
  return h;
}

SlinkHierarchy Build(const Matrix& d) {
  std::vector<int> order(d.size());
  std::iota(order.begin(), order.end(), 0);
  return Build(d, order);
}

// Naive O(n^3) agglomeration: repeatedly merge the two clusters at the
// smallest single-linkage distance. Returns the merge heights in order.
std::vector<double> BruteForceMergeHeights(const Matrix& d) {
  const int n = static_cast<int>(d.size());
  std::vector<std::vector<int>> clusters(n);
  for (int i = 0; i < n; ++i) clusters[i] = {i};
  std::vector<double> heights;
  while (clusters.size() > 1) {
    double best = kInf;
    size_t best_a = 0, best_b = 1;
    for (size_t a = 0; a < clusters.size(); ++a) {
      for (size_t b = a + 1; b < clusters.size(); ++b) {
        double link = kInf;
        for (int i : clusters[a]) {
          for (int j : clusters[b]) link = std::min(link, d[i][j]);
        }
        if (link < best) {
          best = link;
          best_a = a;
          best_b = b;
        }
      }
    }
    heights.push_back(best);
    clusters[best_a].insert(clusters[best_a].end(), clusters[best_b].begin(),
                            clusters[best_b].end());
    clusters.erase(clusters.begin() + best_b);
  }
  return heights;
}

// Connected components of the graph with edges d <= h, labelled by the
// smallest member: the definition of ζ(h).
std::vector<int> BruteForcePartition(const Matrix& d, double h) {
  const int n = static_cast<int>(d.size());
  std::vector<int> label(n, -1);
  for (int s = 0; s < n; ++s) {
    if (label[s] != -1) continue;
    std::vector<int> stack = {s};
    label[s] = s;
    while (!stack.empty()) {
      int i = stack.back();
      stack.pop_back();
      for (int j = 0; j < n; ++j) {
        if (label[j] == -1 && d[i][j] <= h) {
          label[j] = s;
          stack.push_back(j);
        }
      }
    }
  }
  return label;
}

// Relabels a partition so each cluster is named by its smallest member.
std::vector<int> Canonical(const std::vector<int>& labels) {
  std::map<int, int> smallest;
  for (int i = 0; i < static_cast<int>(labels.size()); ++i) {
    smallest.try_emplace(labels[i], i);
  }
  std::vector<int> out(labels.size());
  for (size_t i = 0; i < labels.size(); ++i) out[i] = smallest[labels[i]];
  return out;
}

std::vector<double> SortedFiniteHeights(const SlinkHierarchy& h) {
  std::vector<double> out;
  for (double x : h.height()) {
    if (std::isfinite(x)) out.push_back(x);
  }
  std::sort(out.begin(), out.end());
  return out;
}

void ExpectMatchesBruteForce(const Matrix& d) {
  SlinkHierarchy h = Build(d);
  ASSERT_EQ(h.size(), static_cast<int>(d.size()));
  const int n = h.size();
  // Pointer-representation invariants.
  for (int i = 0; i + 1 < n; ++i) {
    EXPECT_GT(h.pointer()[i], i);
    EXPECT_LT(h.height()[i], h.height()[h.pointer()[i]]);
  }
  EXPECT_EQ(h.pointer()[n - 1], n - 1);
  EXPECT_EQ(h.height()[n - 1], kInf);

  std::vector<double> brute = BruteForceMergeHeights(d);
  std::sort(brute.begin(), brute.end());
  EXPECT_EQ(SortedFiniteHeights(h), brute);

  std::vector<SlinkHierarchy::Merge> dendrogram = h.Dendrogram();
  ASSERT_EQ(dendrogram.size(), static_cast<size_t>(n - 1));
  for (size_t k = 0; k < dendrogram.size(); ++k) {
    EXPECT_EQ(dendrogram[k].height, brute[k]);
    EXPECT_LT(dendrogram[k].left, n + static_cast<int>(k));
    EXPECT_LT(dendrogram[k].right, n + static_cast<int>(k));
  }
  EXPECT_EQ(dendrogram.back().size, n);

  // Partitions at every merge height, between them, and below the lowest.
  std::vector<double> probes = {-1.0};
  for (double x : brute) {
    probes.push_back(x);
    probes.push_back(std::nextafter(x, kInf));
    probes.push_back(std::nextafter(x, -kInf));
  }
  for (double probe : probes) {
    EXPECT_EQ(Canonical(h.ClusterLabelsAtHeight(probe)), BruteForcePartition(d, probe))
        << "at height " << probe;
  }
}

TEST(SlinkTest, MatchesBruteForceOnRandomPoints) {
  std::mt19937 rng(12345);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 2 + trial * 2;
    SCOPED_TRACE(::testing::Message() << "trial " << trial << " n=" << n);
    ExpectMatchesBruteForce(RandomPointDistances(n, 3, rng));
  }
}

TEST(SlinkTest, MatchesBruteForceWithManyTies) {
  std::mt19937 rng(777);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 2 + trial % 15;
    SCOPED_TRACE(::testing::Message() << "trial " << trial << " n=" << n);
    ExpectMatchesBruteForce(RandomTiedDistances(n, rng));
  }
}

TEST(SlinkTest, OrderInvariance) {
  std::mt19937 rng(99);
  for (int trial = 0; trial < 10; ++trial) {
    const Matrix d =
        (trial % 2 == 0) ? RandomPointDistances(25, 4, rng) : RandomTiedDistances(25, rng);
    const int n = static_cast<int>(d.size());
    SlinkHierarchy reference = Build(d);
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    SlinkHierarchy permuted = Build(d, order);

    EXPECT_EQ(SortedFiniteHeights(permuted), SortedFiniteHeights(reference));
    for (double probe : SortedFiniteHeights(reference)) {
      // Map the permuted partition back to the original point numbering.
      std::vector<int> permuted_labels = permuted.ClusterLabelsAtHeight(probe);
      std::vector<int> back(n);
      for (int k = 0; k < n; ++k) back[order[k]] = order[permuted_labels[k]];
      EXPECT_EQ(Canonical(back), Canonical(reference.ClusterLabelsAtHeight(probe)))
          << "trial " << trial << " height " << probe;
    }
  }
}

TEST(SlinkTest, EmptyAndSinglePoint) {
  SlinkHierarchy h;
  EXPECT_EQ(h.size(), 0);
  EXPECT_TRUE(h.Dendrogram().empty());
  EXPECT_TRUE(h.ClusterLabelsAtHeight(1.0).empty());
  h.Insert({});
  EXPECT_THAT(h.pointer(), ElementsAre(0));
  EXPECT_THAT(h.height(), ElementsAre(kInf));
  EXPECT_TRUE(h.Dendrogram().empty());
  EXPECT_THAT(h.ClusterLabelsAtHeight(0.0), ElementsAre(0));
}

TEST(SlinkTest, HandConstructedLine) {
  // Points on a line at 0, 1, 3, 7: merges at 1 (0-1), 2 (1-2), 4 (2-3).
  const std::vector<double> x = {0, 1, 3, 7};
  SlinkHierarchy h;
  for (size_t k = 0; k < x.size(); ++k) {
    std::vector<double> row;
    for (size_t j = 0; j < k; ++j) row.push_back(std::abs(x[k] - x[j]));
    h.Insert(row);
  }
  EXPECT_THAT(h.pointer(), ElementsAre(1, 2, 3, 3));
  EXPECT_THAT(h.height(), ElementsAre(1.0, 2.0, 4.0, kInf));
  std::vector<SlinkHierarchy::Merge> d = h.Dendrogram();
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0].left, 0);
  EXPECT_EQ(d[0].right, 1);
  EXPECT_EQ(d[0].size, 2);
  EXPECT_EQ(d[1].left, 4);  // {0,1}
  EXPECT_EQ(d[1].right, 2);
  EXPECT_EQ(d[1].size, 3);
  EXPECT_EQ(d[2].left, 5);  // {0,1,2}
  EXPECT_EQ(d[2].right, 3);
  EXPECT_EQ(d[2].height, 4.0);
  EXPECT_EQ(d[2].size, 4);
  EXPECT_THAT(h.ClusterLabelsAtHeight(1.5), ElementsAre(1, 1, 2, 3));
  EXPECT_THAT(h.ClusterLabelsAtHeight(2.0), ElementsAre(2, 2, 2, 3));
}

TEST(SlinkTest, HandConstructedTwoPairsReversedInsertion) {
  // Points 0: 10, 1: 0, 2: 11, 3: 1. Pairs {1,3} at 1 and {0,2} at 1; the two
  // pairs join at 9.
  const std::vector<double> x = {10, 0, 11, 1};
  SlinkHierarchy h;
  for (size_t k = 0; k < x.size(); ++k) {
    std::vector<double> row;
    for (size_t j = 0; j < k; ++j) row.push_back(std::abs(x[k] - x[j]));
    h.Insert(row);
  }
  EXPECT_THAT(h.pointer(), ElementsAre(2, 3, 3, 3));
  EXPECT_THAT(h.height(), ElementsAre(1.0, 1.0, 9.0, kInf));
  std::vector<SlinkHierarchy::Merge> d = h.Dendrogram();
  ASSERT_EQ(d.size(), 3u);
  // Tie at height 1 broken by the lower point index: 0 first.
  EXPECT_EQ(d[0].left, 0);
  EXPECT_EQ(d[0].right, 2);
  EXPECT_EQ(d[1].left, 1);
  EXPECT_EQ(d[1].right, 3);
  EXPECT_EQ(d[2].left, 4);
  EXPECT_EQ(d[2].right, 5);
  EXPECT_THAT(h.ClusterLabelsAtHeight(1.0), ElementsAre(2, 3, 2, 3));
}

TEST(SlinkTest, FromArraysRoundTrip) {
  std::mt19937 rng(5);
  SlinkHierarchy h = Build(RandomPointDistances(12, 2, rng));
  absl::StatusOr<SlinkHierarchy> restored = SlinkHierarchy::FromArrays(h.pointer(), h.height());
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ(restored->pointer(), h.pointer());
  EXPECT_EQ(restored->height(), h.height());
  // Restored hierarchies keep growing like the original.
  std::vector<double> row(12, 0.5);
  h.Insert(row);
  restored->Insert(row);
  EXPECT_EQ(restored->pointer(), h.pointer());
  EXPECT_EQ(restored->height(), h.height());
  EXPECT_TRUE(SlinkHierarchy::FromArrays({}, {}).ok());
}

TEST(SlinkTest, FromArraysRejectsCorruptArrays) {
  auto expect_invalid = [](std::vector<int> p, std::vector<double> l, const char* needle) {
    absl::StatusOr<SlinkHierarchy> h = SlinkHierarchy::FromArrays(std::move(p), std::move(l));
    ASSERT_FALSE(h.ok());
    EXPECT_EQ(h.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(h.status().message()), ::testing::HasSubstr(needle));
  };
  expect_invalid({1, 1}, {0.5}, "differ in size");
  expect_invalid({1, 0}, {0.5, kInf}, "pointer[1]");
  expect_invalid({1, 1}, {0.5, 3.0}, "height[1]");
  expect_invalid({0, 1}, {0.5, kInf}, "pointer[0]");
  expect_invalid({5, 1}, {0.5, kInf}, "pointer[0]");
  expect_invalid({1, 1}, {-0.5, kInf}, "height[0]");
  expect_invalid({1, 1}, {std::nan(""), kInf}, "height[0]");
  expect_invalid({1, 2, 2}, {2.0, 1.0, kInf}, "not below");
  expect_invalid({1, 2, 2}, {1.0, 1.0, kInf}, "not below");
}

TEST(SlinkTest, InsertInPlaceReportsRewiredPointsAndTheRootHeight) {
  std::mt19937 rng(17);
  for (const bool tied : {false, true}) {
    const Matrix d = tied ? RandomTiedDistances(40, rng) : RandomPointDistances(40, 3, rng);
    SlinkHierarchy copying, in_place;
    for (int k = 0; k < 40; ++k) {
      std::vector<double> row(k);
      for (int j = 0; j < k; ++j) row[j] = d[k][j];
      const std::vector<int> before = in_place.pointer();
      copying.Insert(row);
      std::vector<SlinkHierarchy::Rewired> rewired = {{-1, -1}};  // appended to, not cleared
      in_place.InsertInPlace(row, &rewired);
      ASSERT_EQ(in_place.pointer(), copying.pointer());
      ASSERT_EQ(in_place.height(), copying.height());
      ASSERT_EQ(rewired.front().point, -1);
      std::vector<std::pair<int, int>> expected, got;
      for (int i = 0; i < k; ++i) {
        if (in_place.pointer()[i] != before[i]) expected.push_back({i, before[i]});
      }
      for (size_t r = 1; r < rewired.size(); ++r) {
        EXPECT_EQ(in_place.pointer()[rewired[r].point], k);
        got.push_back({rewired[r].point, rewired[r].old_pointer});
      }
      std::sort(got.begin(), got.end());
      ASSERT_EQ(got, expected) << "insert " << k;
      double max_finite = 0.0;
      for (int i = 0; i + 1 < in_place.size(); ++i) {
        max_finite = std::max(max_finite, in_place.height()[i]);
      }
      ASSERT_EQ(in_place.max_finite_height(), max_finite);
    }
    absl::StatusOr<SlinkHierarchy> restored =
        SlinkHierarchy::FromArrays(in_place.pointer(), in_place.height());
    ASSERT_TRUE(restored.ok());
    EXPECT_EQ(restored->max_finite_height(), in_place.max_finite_height());
  }
}

}  // namespace
}  // namespace topos
