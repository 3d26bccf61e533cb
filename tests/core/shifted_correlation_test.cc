#include "core/shifted_correlation.h"

#include <cmath>
#include <span>
#include <vector>

#include "gtest/gtest.h"

namespace topos {
namespace {

double Pearson(const std::vector<float>& a, const std::vector<float>& b) {
  double ma = 0, mb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= a.size();
  mb /= b.size();
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

// Five columns of three values, each column a distinct pattern.
std::vector<float> Columns(const std::vector<std::vector<float>>& columns) {
  std::vector<float> v;
  for (const auto& c : columns) v.insert(v.end(), c.begin(), c.end());
  return v;
}

const std::vector<std::vector<float>> kPatterns = {{1, 0, 0}, {0, 3, 1}, {2, 2, 0},
                                                   {0, 0, 4}, {5, 1, 2}, {1, 4, 4}};

TEST(ShiftedCorrelationTest, NoShiftIsPearson) {
  const std::vector<float> a = Columns({kPatterns[0], kPatterns[1], kPatterns[2], kPatterns[3]});
  const std::vector<float> b = Columns({kPatterns[4], kPatterns[1], kPatterns[0], kPatterns[5]});
  EXPECT_NEAR(ShiftedCorrelation(a, b, 3, 0), Pearson(a, b), 1e-12);
}

TEST(ShiftedCorrelationTest, AViewShiftedByOneColumnCorrelatesFully) {
  // b sees a's columns 1..3 one column further left, and something new at its
  // right edge: what a camera a little to the side sees.
  const std::vector<float> a = Columns({kPatterns[0], kPatterns[1], kPatterns[2], kPatterns[3]});
  const std::vector<float> b = Columns({kPatterns[1], kPatterns[2], kPatterns[3], kPatterns[4]});
  const double rigid = ShiftedCorrelation(a, b, 3, 0);
  EXPECT_LT(rigid, 0.5);
  EXPECT_NEAR(ShiftedCorrelation(a, b, 3, 1), 1.0, 1e-12);
  // The other direction is found as well (symmetric in a and b).
  EXPECT_NEAR(ShiftedCorrelation(b, a, 3, 1), 1.0, 1e-12);
  // A larger allowance still finds it.
  EXPECT_NEAR(ShiftedCorrelation(a, b, 3, 2), 1.0, 1e-12);
}

TEST(ShiftedCorrelationTest, NeverBelowTheRigidCorrelation) {
  const std::vector<float> a = Columns({kPatterns[5], kPatterns[3], kPatterns[0], kPatterns[2]});
  const std::vector<float> b = Columns({kPatterns[1], kPatterns[4], kPatterns[2], kPatterns[0]});
  EXPECT_GE(ShiftedCorrelation(a, b, 3, 1), ShiftedCorrelation(a, b, 3, 0));
}

TEST(ShiftedCorrelationTest, ConstantOverlapCorrelatesZero) {
  const std::vector<float> a(12, 2.0f);
  const std::vector<float> b = Columns({kPatterns[0], kPatterns[1], kPatterns[2], kPatterns[3]});
  EXPECT_EQ(ShiftedCorrelation(a, b, 3, 1), 0.0);
}

TEST(ShiftedCorrelationDeathTest, RejectsLayoutsThatDoNotFit) {
  const std::vector<float> a(12, 1.0f);
  const std::vector<float> b(12, 1.0f);
  EXPECT_DEATH(ShiftedCorrelation(a, b, 5, 0), "do not fit");  // 12 is not 5 k
  EXPECT_DEATH(ShiftedCorrelation(a, b, 3, 4), "do not fit");  // no overlap left
  EXPECT_DEATH(ShiftedCorrelation(a, std::vector<float>(9, 1.0f), 3, 1), "do not fit");
}

// The batched form gives every pair's ρ_S as the pairwise function does,
// for every shift, with a constant view (correlation 0) among them.
TEST(ShiftedCorrelationTest, MatrixEqualsEveryPair) {
  std::vector<std::vector<float>> views;
  for (int v = 0; v < 7; ++v) {
    std::vector<float> x(24);
    for (int i = 0; i < 24; ++i) x[i] = 1.0f + std::sin(0.7f * i * (v + 1) + v);
    views.push_back(x);
  }
  views.push_back(std::vector<float>(24, 2.0f));
  std::vector<std::span<const float>> a, b;
  for (int v = 0; v < 3; ++v) a.emplace_back(views[v]);
  for (int v = 3; v < 8; ++v) b.emplace_back(views[v]);
  a.emplace_back(views[7]);
  for (int shift = 0; shift <= 2; ++shift) {
    const std::vector<double> m = ShiftedCorrelationMatrix(a, b, 4, shift);
    ASSERT_EQ(m.size(), a.size() * b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      for (size_t j = 0; j < b.size(); ++j) {
        EXPECT_NEAR(m[i * b.size() + j], ShiftedCorrelation(a[i], b[j], 4, shift), 1e-12)
            << i << " " << j << " shift " << shift;
      }
    }
  }
  EXPECT_TRUE(ShiftedCorrelationMatrix({}, b, 4, 1).empty());
}

}  // namespace
}  // namespace topos
