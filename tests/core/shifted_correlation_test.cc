#include "core/shifted_correlation.h"

#include <cmath>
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

const std::vector<std::vector<float>> kPatterns = {
    {1, 0, 0}, {0, 3, 1}, {2, 2, 0}, {0, 0, 4}, {5, 1, 2}, {1, 4, 4}};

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

}  // namespace
}  // namespace topos
