#include "core/subplaces.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "core/frame_features.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace topos {
namespace {

using ::testing::ElementsAre;
using ::testing::ElementsAreArray;

// A 600-d descriptor at (x, y) in the plane of coordinates 0 and 1, on a
// constant base, with a little noise on the other coordinates.
std::vector<float> PointAt(float x, float y, std::mt19937& rng, float noise = 0.01f) {
  std::uniform_real_distribution<float> jitter(-noise, noise);
  std::vector<float> d(kBubbleDescriptorLength, 5.0f);
  for (float& v : d) v += jitter(rng);
  d[0] += x;
  d[1] += y;
  return d;
}

SlinkHierarchy BuildHierarchy(const std::vector<std::vector<float>>& descriptors) {
  SlinkHierarchy h;
  for (size_t i = 0; i < descriptors.size(); ++i) {
    InsertDescriptor(std::span(descriptors).first(i), descriptors[i], &h);
  }
  return h;
}

std::vector<int> Range(int begin, int end) {
  std::vector<int> out(end - begin);
  std::iota(out.begin(), out.end(), begin);
  return out;
}

std::vector<Subplace> Compute(const std::vector<std::vector<float>>& descriptors, int tau_d) {
  absl::StatusOr<std::vector<Subplace>> s =
      ComputeSubplaces(BuildHierarchy(descriptors), descriptors, tau_d);
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? *s : std::vector<Subplace>{};
}

TEST(DescriptorDistanceTest, Euclidean) {
  std::vector<float> a = {0, 0, 3};
  std::vector<float> b = {4, 0, 0};
  EXPECT_DOUBLE_EQ(DescriptorDistance(a, b), 5.0);
  EXPECT_DOUBLE_EQ(DescriptorDistance(a, a), 0.0);
}

TEST(SubplaceCutHeightTest, CutsBelowTheLargestGap) {
  // 1-d points {0, 1, 2, 10, 11}: merge heights 1, 1, 1, 8. Levels {0, 1, 8};
  // the largest gap is 1 -> 8, so eq. 3.6 cuts at 1 (two clusters). The
  // original code cut one level higher and returned a single cluster.
  SlinkHierarchy h;
  const std::vector<double> x = {0, 1, 2, 10, 11};
  for (size_t k = 0; k < x.size(); ++k) {
    std::vector<double> row;
    for (size_t j = 0; j < k; ++j) row.push_back(std::abs(x[k] - x[j]));
    h.Insert(row);
  }
  EXPECT_EQ(SubplaceCutHeight(h), 1.0);
  EXPECT_THAT(h.ClusterLabelsAtHeight(1.0), ElementsAre(2, 2, 2, 4, 4));
}

TEST(SubplaceCutHeightTest, LevelZeroCountsAndTiesPickTheHigherLevel) {
  // 1-d points {0, 1, 2}: levels {0, 1}; the only gap starts at 0.
  SlinkHierarchy line;
  line.Insert({});
  line.Insert(std::vector<double>{1});
  line.Insert(std::vector<double>{2, 1});
  EXPECT_EQ(SubplaceCutHeight(line), 0.0);
  // 1-d points {0, 1, 3}: levels {0, 1, 2}, gaps 1 and 1: the higher wins.
  SlinkHierarchy tie;
  tie.Insert({});
  tie.Insert(std::vector<double>{1});
  tie.Insert(std::vector<double>{3, 2});
  EXPECT_EQ(SubplaceCutHeight(tie), 1.0);
  // Fewer than two levels: the top (one cluster).
  SlinkHierarchy single;
  single.Insert({});
  EXPECT_EQ(SubplaceCutHeight(single), 0.0);
  SlinkHierarchy duplicates;
  duplicates.Insert({});
  duplicates.Insert(std::vector<double>{0});
  EXPECT_EQ(SubplaceCutHeight(duplicates), 0.0);
  EXPECT_THAT(duplicates.ClusterLabelsAtHeight(0.0), ElementsAre(1, 1));
}

TEST(SubplacesTest, TwoTightWellSeparatedClusters) {
  std::mt19937 rng(1);
  std::vector<std::vector<float>> d;
  for (int i = 0; i < 10; ++i) d.push_back(PointAt(0, 0, rng));
  for (int i = 0; i < 8; ++i) d.push_back(PointAt(10, 0, rng));
  // Interleave a few more of the first cluster after the second.
  for (int i = 0; i < 3; ++i) d.push_back(PointAt(0, 0, rng));
  std::vector<Subplace> s = Compute(d, 5);
  ASSERT_EQ(s.size(), 2u);
  std::vector<int> first = Range(0, 10);
  for (int i = 18; i < 21; ++i) first.push_back(i);
  EXPECT_THAT(s[0].members, ElementsAreArray(first));
  EXPECT_THAT(s[1].members, ElementsAreArray(Range(10, 18)));
  ASSERT_EQ(s[1].mean.size(), static_cast<size_t>(kBubbleDescriptorLength));
  EXPECT_NEAR(s[0].mean[0], 5.0f, 0.02f);
  EXPECT_NEAR(s[1].mean[0], 15.0f, 0.02f);
  // The mean is exactly the members' mean.
  std::vector<float> expected = MeanDescriptor(d, s[1].members);
  EXPECT_EQ(s[1].mean, expected);
  double sum = 0;
  for (int m : s[1].members) sum += d[m][7];
  EXPECT_NEAR(s[1].mean[7], sum / 8.0, 1e-5);
}

TEST(SubplacesTest, SmallOutlierClusterIsDropped) {
  // A at (0,0), B at (10,0), a 3-frame outlier cluster O at (5, 9.2), about
  // 10.5 from both: the largest gap is between the intra-cluster levels and
  // 10, so the cut gives three clusters, and O (3 <= tau_d) is dropped.
  std::mt19937 rng(2);
  std::vector<std::vector<float>> d;
  for (int i = 0; i < 7; ++i) d.push_back(PointAt(0, 0, rng));
  for (int i = 0; i < 3; ++i) d.push_back(PointAt(5, 9.2f, rng));
  for (int i = 0; i < 9; ++i) d.push_back(PointAt(10, 0, rng));
  std::vector<Subplace> s = Compute(d, 5);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_THAT(s[0].members, ElementsAreArray(Range(0, 7)));
  EXPECT_THAT(s[1].members, ElementsAreArray(Range(10, 19)));
}

TEST(SubplacesTest, ClusterOfExactlyTauDIsDropped) {
  std::mt19937 rng(3);
  std::vector<std::vector<float>> d;
  for (int i = 0; i < 6; ++i) d.push_back(PointAt(0, 0, rng));
  for (int i = 0; i < 5; ++i) d.push_back(PointAt(10, 0, rng));
  std::vector<Subplace> s = Compute(d, 5);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_THAT(s[0].members, ElementsAreArray(Range(0, 6)));
  // With tau_d = 4 both are kept.
  EXPECT_EQ(Compute(d, 4).size(), 2u);
}

TEST(SubplacesTest, AllClustersSmallKeepsOneSubplaceOfEverything) {
  std::mt19937 rng(4);
  std::vector<std::vector<float>> d;
  for (int i = 0; i < 3; ++i) d.push_back(PointAt(0, 0, rng));
  for (int i = 0; i < 3; ++i) d.push_back(PointAt(10, 0, rng));
  std::vector<Subplace> s = Compute(d, 5);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_THAT(s[0].members, ElementsAreArray(Range(0, 6)));
  EXPECT_EQ(s[0].mean, MeanDescriptor(d, s[0].members));
}

TEST(SubplacesTest, UniformlySpreadFramesFormOneSubplace) {
  // Evenly spaced frames: the largest gap is 0 -> first merge, the cut gives
  // singletons, and the place stays one subplace.
  std::vector<std::vector<float>> d;
  std::mt19937 rng(5);
  for (int i = 0; i < 12; ++i) d.push_back(PointAt(static_cast<float>(i), 0, rng, 0.0f));
  std::vector<Subplace> s = Compute(d, 5);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].members.size(), 12u);
}

TEST(SubplacesTest, TinyPlaces) {
  std::mt19937 rng(6);
  std::vector<std::vector<float>> none;
  EXPECT_TRUE(Compute(none, 5).empty());
  std::vector<std::vector<float>> one = {PointAt(0, 0, rng)};
  std::vector<Subplace> s1 = Compute(one, 5);
  ASSERT_EQ(s1.size(), 1u);
  EXPECT_THAT(s1[0].members, ElementsAre(0));
  EXPECT_EQ(s1[0].mean, one[0]);
  std::vector<std::vector<float>> two = {PointAt(0, 0, rng), PointAt(3, 0, rng)};
  std::vector<Subplace> s2 = Compute(two, 5);
  ASSERT_EQ(s2.size(), 1u);
  EXPECT_THAT(s2[0].members, ElementsAre(0, 1));
  // n = 2 with tau_d = 0: the cut at 0 gives two singleton subplaces.
  std::vector<Subplace> s2_keep = Compute(two, 0);
  ASSERT_EQ(s2_keep.size(), 2u);
  EXPECT_THAT(s2_keep[0].members, ElementsAre(0));
  EXPECT_THAT(s2_keep[1].members, ElementsAre(1));
}

TEST(SubplacesTest, DeterministicAndOrderInvariant) {
  std::mt19937 rng(7);
  std::vector<std::vector<float>> d;
  std::normal_distribution<float> spread(0.0f, 0.3f);
  for (int i = 0; i < 40; ++i) {
    const float cx = (i % 3) * 6.0f;
    d.push_back(PointAt(cx + spread(rng), spread(rng), rng, 0.05f));
  }
  std::vector<Subplace> a = Compute(d, 5);
  std::vector<Subplace> b = Compute(d, 5);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].members, b[k].members);
    EXPECT_EQ(a[k].mean, b[k].mean);
  }
  // Reversed insertion order: the same member sets, mapped back.
  std::vector<std::vector<float>> reversed(d.rbegin(), d.rend());
  std::vector<Subplace> r = Compute(reversed, 5);
  auto as_sets = [](const std::vector<Subplace>& s, bool reverse_index, int n) {
    std::vector<std::vector<int>> sets;
    for (const Subplace& p : s) {
      std::vector<int> m;
      for (int i : p.members) m.push_back(reverse_index ? n - 1 - i : i);
      std::sort(m.begin(), m.end());
      sets.push_back(m);
    }
    std::sort(sets.begin(), sets.end());
    return sets;
  };
  EXPECT_EQ(as_sets(r, true, 40), as_sets(a, false, 40));
  EXPECT_EQ(a.size(), 3u);
}

TEST(SubplacesTest, RejectsBadArguments) {
  std::mt19937 rng(8);
  std::vector<std::vector<float>> d = {PointAt(0, 0, rng), PointAt(1, 0, rng)};
  SlinkHierarchy h = BuildHierarchy(d);
  std::vector<std::vector<float>> fewer = {d[0]};
  absl::StatusOr<std::vector<Subplace>> s = ComputeSubplaces(h, fewer, 5);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  s = ComputeSubplaces(h, d, -1);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.status().message()), ::testing::HasSubstr("tau_d"));
  std::vector<std::vector<float>> ragged = {d[0], std::vector<float>(3, 1.0f)};
  s = ComputeSubplaces(h, ragged, 5);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace topos
