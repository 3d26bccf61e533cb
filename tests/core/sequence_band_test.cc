// BestBand (core/sequence_band.h): the best diagonal band of a query x
// reference similarity matrix, with the frames inside the reference counted.
#include "core/sequence_band.h"

#include <cmath>
#include <vector>

#include "gtest/gtest.h"

namespace topos {
namespace {

constexpr double kSlope1[] = {1.0};
constexpr double kSlopes[] = {0.8, 1.0, 1.25};

// n x m similarities: 0.1 everywhere, `high` on j = offset + round(slope i).
std::vector<double> Diagonal(int n, int m, int offset, double slope, double high) {
  std::vector<double> s(static_cast<size_t>(n) * m, 0.1);
  for (int i = 0; i < n; ++i) {
    const int j = offset + static_cast<int>(std::lround(slope * i));
    if (j >= 0 && j < m) s[static_cast<size_t>(i) * m + j] = high;
  }
  return s;
}

TEST(SequenceBandTest, FindsTheDiagonalInsideTheReference) {
  const std::vector<double> s = Diagonal(5, 12, 4, 1.0, 0.9);
  const BandAlignment a = BestBand(s, 5, 12, kSlopes, 3);
  EXPECT_EQ(a.offset, 4);
  EXPECT_EQ(a.slope, 1.0);
  EXPECT_EQ(a.inside, 5);
  EXPECT_DOUBLE_EQ(a.score, 0.9);
}

TEST(SequenceBandTest, FindsASlowerRevisit) {
  // A revisit at 1.25 reference frames per query frame.
  const std::vector<double> s = Diagonal(9, 20, 2, 1.25, 0.8);
  const BandAlignment a = BestBand(s, 9, 20, kSlopes, 5);
  EXPECT_EQ(a.slope, 1.25);
  EXPECT_EQ(a.offset, 2);
  EXPECT_DOUBLE_EQ(a.score, 0.8);
}

// A band that runs off the reference's end counts only the frames inside,
// and must hold min_inside of them.
TEST(SequenceBandTest, BandOffTheEndNeedsMinInside) {
  // Query frames 0-2 match reference frames 3-5 (the reference's last
  // three); query frames 3-5 would lie beyond it.
  const std::vector<double> s = Diagonal(6, 6, 3, 1.0, 0.9);
  BandAlignment a = BestBand(s, 6, 6, kSlope1, 3);
  EXPECT_EQ(a.offset, 3);
  EXPECT_EQ(a.inside, 3);
  EXPECT_DOUBLE_EQ(a.score, 0.9);
  // With a majority of four frames asked, that band is out; the best band
  // holding four frames mixes the diagonal with the background.
  a = BestBand(s, 6, 6, kSlope1, 4);
  EXPECT_GE(a.inside, 4);
  EXPECT_LT(a.score, 0.9);
}

TEST(SequenceBandTest, NothingFitsGivesMinusInfinity) {
  const std::vector<double> s(3 * 2, 0.5);
  EXPECT_TRUE(std::isinf(BestBand(s, 3, 2, kSlope1, 3).score));  // m < min_inside
  EXPECT_TRUE(std::isinf(BestBand(s, 3, 3, kSlope1, 1).score));  // wrong size
  EXPECT_TRUE(std::isinf(BestBand(s, 3, 2, kSlope1, 0).score));
  EXPECT_FALSE(std::isinf(BestBand(s, 3, 2, kSlope1, 2).score));
}

}  // namespace
}  // namespace topos
