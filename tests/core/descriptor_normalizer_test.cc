#include "core/descriptor_normalizer.h"

#include <cmath>
#include <limits>
#include <vector>

#include "core/frame_features.h"
#include "gtest/gtest.h"

namespace topos {
namespace {

// Descriptors whose dimension d takes value base[d] + k * step[d] in
// descriptor k, so the mean and spread of every dimension are known.
std::vector<std::vector<float>> Ramp(int count, float step_scale) {
  std::vector<std::vector<float>> out(count, std::vector<float>(kBubbleDescriptorLength));
  for (int k = 0; k < count; ++k) {
    for (int d = 0; d < kBubbleDescriptorLength; ++d) {
      out[k][d] = 1.0f + 0.01f * d + step_scale * (1 + d % 7) * k;
    }
  }
  return out;
}

TEST(DescriptorNormalizerTest, StandardisesEveryDimensionOfTheReferences) {
  const auto refs = Ramp(5, 0.1f);
  auto n = DescriptorNormalizer::Fit(refs);
  ASSERT_TRUE(n.ok()) << n.status();
  EXPECT_EQ(n->output_length(), kBubbleDescriptorLength);
  std::vector<double> sum(kBubbleDescriptorLength, 0), squares(kBubbleDescriptorLength, 0);
  for (const auto& r : refs) {
    auto z = n->Apply(r);
    ASSERT_TRUE(z.ok());
    for (int d = 0; d < kBubbleDescriptorLength; ++d) {
      sum[d] += (*z)[d];
      squares[d] += (*z)[d] * (*z)[d];
    }
  }
  for (int d = 0; d < kBubbleDescriptorLength; ++d) {
    EXPECT_NEAR(sum[d] / 5, 0.0, 1e-4) << d;
    EXPECT_NEAR(squares[d] / 5, 1.0, 1e-3) << d;
  }
}

TEST(DescriptorNormalizerTest, DropsHueDcAndConstantDimensions) {
  auto refs = Ramp(4, 0.1f);
  for (auto& r : refs) r[3] = 2.0f;  // constant: order 3 harmonic of block 0
  DescriptorNormalizerOptions options;
  options.use_hue = false;
  auto n = DescriptorNormalizer::Fit(refs, options);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->output_length(), kIntensityBlockLength - 1);
  options.min_harmonic_order = 1;  // drops the DC of each of the 5 blocks
  n = DescriptorNormalizer::Fit(refs, options);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->output_length(), kIntensityBlockLength - 1 - kBubbleFilterCount);
  options.min_harmonic_order = 2;  // also (0,1) and (1,0)
  n = DescriptorNormalizer::Fit(refs, options);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->output_length(), kIntensityBlockLength - 1 - 3 * kBubbleFilterCount);
}

TEST(DescriptorNormalizerTest, RefitUsesTheNewStatistics) {
  auto n = DescriptorNormalizer::Fit(Ramp(5, 0.1f));
  ASSERT_TRUE(n.ok());
  auto shifted = Ramp(5, 0.2f);
  for (auto& r : shifted) {
    for (float& v : r) v += 3.0f;
  }
  auto refit = n->Refit(shifted);
  ASSERT_TRUE(refit.ok());
  // The middle descriptor of a ramp is at the mean: z = 0 under its own
  // statistics, not under the original ones.
  auto own = refit->Apply(shifted[2]);
  auto other = n->Apply(shifted[2]);
  ASSERT_TRUE(own.ok() && other.ok());
  for (float v : *own) EXPECT_NEAR(v, 0.0f, 1e-4f);
  EXPECT_GT(std::abs((*other)[0]), 1.0f);
}

TEST(DescriptorNormalizerTest, BlockStandardisationRemovesAFrameWideGain) {
  // Three references with varied blocks; a query equal to reference 1 with
  // every value scaled and shifted maps to reference 1's output only when
  // blocks are standardised per frame.
  const auto refs = Ramp(3, 0.1f);
  std::vector<float> gained = refs[1];
  for (float& v : gained) v = 0.5f * v + 0.2f;
  DescriptorNormalizerOptions options;
  options.standardize_blocks_per_frame = true;
  auto blocked = DescriptorNormalizer::Fit(refs, options);
  auto plain = DescriptorNormalizer::Fit(refs);
  ASSERT_TRUE(blocked.ok() && plain.ok()) << blocked.status();
  auto a = blocked->Apply(refs[1]), b = blocked->Apply(gained);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(EuclideanDistance(*a, *b), 1e-2);
  auto c = plain->Apply(refs[1]), d = plain->Apply(gained);
  ASSERT_TRUE(c.ok() && d.ok());
  EXPECT_GT(EuclideanDistance(*c, *d), 1.0);
}

TEST(DescriptorNormalizerTest, BadInputIsAnError) {
  EXPECT_FALSE(DescriptorNormalizer::Fit(Ramp(1, 0.1f)).ok());
  auto short_refs = Ramp(3, 0.1f);
  short_refs[1].pop_back();
  EXPECT_FALSE(DescriptorNormalizer::Fit(short_refs).ok());
  auto nan_refs = Ramp(3, 0.1f);
  nan_refs[2][7] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(DescriptorNormalizer::Fit(nan_refs).ok());
  DescriptorNormalizerOptions negative;
  negative.min_harmonic_order = -1;
  EXPECT_FALSE(DescriptorNormalizer::Fit(Ramp(3, 0.1f), negative).ok());
  const auto constant = Ramp(3, 0.0f);
  EXPECT_EQ(DescriptorNormalizer::Fit(constant).status().code(),
            absl::StatusCode::kFailedPrecondition);
  auto n = DescriptorNormalizer::Fit(Ramp(3, 0.1f));
  ASSERT_TRUE(n.ok());
  EXPECT_FALSE(n->Apply(std::vector<float>(10, 1.0f)).ok());
  EXPECT_FALSE(n->Refit(Ramp(1, 0.1f)).ok());
}

TEST(DescriptorNormalizerTest, Distances) {
  const std::vector<float> x = {3, 0}, y = {0, 4}, z = {6, 0};
  EXPECT_DOUBLE_EQ(EuclideanDistance(x, y), 5.0);
  EXPECT_DOUBLE_EQ(CosineDistance(x, y), 1.0);
  EXPECT_NEAR(CosineDistance(x, z), 0.0, 1e-12);
  const std::vector<float> minus = {-3, 0}, zero = {0, 0};
  EXPECT_DOUBLE_EQ(CosineDistance(x, minus), 2.0);
  EXPECT_DOUBLE_EQ(CosineDistance(x, zero), 1.0);
}

}  // namespace
}  // namespace topos
