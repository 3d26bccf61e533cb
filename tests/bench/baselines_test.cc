#include "bench/lib/baselines.h"

#include <cstdio>
#include <vector>

#include "bench/lib/retrieval_metrics.h"
#include "bench/lib/synthetic_site.h"
#include "gtest/gtest.h"
#include "opencv2/imgproc.hpp"

namespace topos::bench {
namespace {

cv::Mat RandomImage(int seed, int width = 320, int height = 240) {
  cv::Mat image(height, width, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(image, image, cv::Size(5, 5), 1.5);
  return image;
}

TEST(ThumbnailTest, BlocksAreZeroMeanUnitVariance) {
  auto thumb = PatchNormalizedThumbnail(RandomImage(1));
  ASSERT_TRUE(thumb.ok()) << thumb.status();
  ASSERT_EQ(thumb->type(), CV_32FC1);
  ASSERT_EQ(thumb->cols, 64);
  ASSERT_EQ(thumb->rows, 32);
  for (int y = 0; y < 32; y += 8) {
    for (int x = 0; x < 64; x += 8) {
      cv::Scalar mean, stddev;
      cv::meanStdDev((*thumb)(cv::Rect(x, y, 8, 8)), mean, stddev);
      EXPECT_NEAR(mean[0], 0.0, 1e-4);
      EXPECT_NEAR(stddev[0], 1.0, 1e-4);
    }
  }
}

TEST(ThumbnailTest, FlatFrameGivesZerosNotNan) {
  auto thumb = PatchNormalizedThumbnail(cv::Mat(100, 200, CV_8UC1, cv::Scalar(77)));
  ASSERT_TRUE(thumb.ok());
  EXPECT_EQ(cv::countNonZero(*thumb), 0);
}

TEST(ThumbnailTest, InvariantToGainAndOffset) {
  const cv::Mat frame = RandomImage(2);
  cv::Mat darker;
  frame.convertTo(darker, CV_8U, 0.5, 10);  // a dimmer, lower-contrast exposure
  auto a = PatchNormalizedThumbnail(frame);
  auto b = PatchNormalizedThumbnail(darker);
  auto other = PatchNormalizedThumbnail(RandomImage(3));
  ASSERT_TRUE(a.ok() && b.ok() && other.ok());
  auto d = ThumbnailDistanceMatrix({*b, *other}, {*a});
  ASSERT_TRUE(d.ok());
  // The same scene under another gain is far closer than another scene.
  EXPECT_LT(d->at<float>(0, 0), 0.1 * d->at<float>(1, 0));
}

TEST(ThumbnailTest, DistanceMatrixIsSumOfAbsoluteDifferences) {
  cv::Mat a = cv::Mat::zeros(32, 64, CV_32F), b = cv::Mat::zeros(32, 64, CV_32F);
  b.at<float>(0, 0) = 2.0f;
  b.at<float>(5, 7) = -1.5f;
  auto d = ThumbnailDistanceMatrix({a, b}, {a, b, a});
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d->rows, 2);
  ASSERT_EQ(d->cols, 3);
  EXPECT_FLOAT_EQ(d->at<float>(0, 0), 0.0f);
  EXPECT_FLOAT_EQ(d->at<float>(0, 1), 3.5f);
  EXPECT_FLOAT_EQ(d->at<float>(1, 2), 3.5f);
  EXPECT_FLOAT_EQ(d->at<float>(1, 1), 0.0f);
}

TEST(ThumbnailTest, RejectsBadInput) {
  EXPECT_FALSE(PatchNormalizedThumbnail(cv::Mat()).ok());
  EXPECT_FALSE(PatchNormalizedThumbnail(cv::Mat::zeros(10, 10, CV_32FC1)).ok());
  ThumbnailOptions bad;
  bad.patch = 7;
  auto s = PatchNormalizedThumbnail(RandomImage(1), bad);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("width"), std::string::npos);
  EXPECT_FALSE(ThumbnailDistanceMatrix({}, {cv::Mat::zeros(32, 64, CV_32F)}).ok());
  EXPECT_FALSE(
      ThumbnailDistanceMatrix({cv::Mat::zeros(32, 64, CV_32F)}, {cv::Mat::zeros(16, 64, CV_32F)})
          .ok());
}

TEST(OrbTest, SameFrameMatchesItselfFarBetterThanAnother) {
  const cv::Mat a = RandomImage(4, 640, 480), b = RandomImage(5, 640, 480);
  auto da = OrbDescriptors(a);
  auto db = OrbDescriptors(b);
  ASSERT_TRUE(da.ok() && db.ok());
  EXPECT_GT(da->rows, 100);
  EXPECT_LE(da->rows, 500);
  EXPECT_EQ(da->cols, 32);
  auto s = OrbSimilarityMatrix({*da, *db}, {*da, *db});
  ASSERT_TRUE(s.ok());
  // Against itself every descriptor's nearest neighbour is at distance 0.
  EXPECT_GT(s->at<float>(0, 0), 0.9 * da->rows);
  EXPECT_LT(s->at<float>(0, 1), 0.1 * da->rows);
  EXPECT_LT(s->at<float>(1, 0), 0.1 * db->rows);
}

TEST(OrbTest, FeaturelessFrameScoresZero) {
  auto blank = OrbDescriptors(cv::Mat(240, 320, CV_8UC1, cv::Scalar(128)));
  ASSERT_TRUE(blank.ok());
  EXPECT_EQ(blank->rows, 0);
  auto textured = OrbDescriptors(RandomImage(6));
  ASSERT_TRUE(textured.ok());
  auto s = OrbSimilarityMatrix({*blank, *textured}, {*blank, *textured});
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->at<float>(0, 0), 0.0f);
  EXPECT_EQ(s->at<float>(0, 1), 0.0f);
  EXPECT_EQ(s->at<float>(1, 0), 0.0f);
  EXPECT_GT(s->at<float>(1, 1), 0.0f);
}

TEST(OrbTest, RejectsBadInput) {
  EXPECT_FALSE(OrbDescriptors(cv::Mat()).ok());
  OrbOptions bad;
  bad.ratio = 1.5;
  auto s = OrbDescriptors(RandomImage(1), bad);
  EXPECT_NE(s.status().message().find("ratio"), std::string::npos);
  EXPECT_FALSE(OrbSimilarityMatrix({}, {}).ok());
  EXPECT_FALSE(
      OrbSimilarityMatrix({cv::Mat::zeros(3, 8, CV_8U)}, {cv::Mat::zeros(3, 32, CV_8U)}).ok());
}

// The thumbnail baseline recognises a synthetic cloudy traversal from a
// second cloudy traversal of the same route, shifted by half a frame: a
// sanity check of the whole chain, metrics included.
TEST(BaselinesTest, RecogniseSyntheticRevisitUnderSameLight) {
  SiteOptions options;
  options.frames = 200;
  options.width = 160;
  options.height = 120;
  options.seed = 3;
  auto first = SyntheticSite::Create(options);
  ASSERT_TRUE(first.ok());
  options.route_offset_m = first->route_length_m() / options.frames / 2;
  auto second = SyntheticSite::Create(options);
  ASSERT_TRUE(second.ok());
  std::vector<cv::Mat> q, r;
  for (int i = 0; i < options.frames; ++i) {
    r.push_back(*PatchNormalizedThumbnail(*first->Render(i)));
    q.push_back(*PatchNormalizedThumbnail(*second->Render(i)));
  }
  auto d = ThumbnailDistanceMatrix(q, r);
  ASSERT_TRUE(d.ok());
  auto truth = RetrievalGroundTruth::ByIndex(options.frames, options.frames, 1);
  ASSERT_TRUE(truth.ok());
  auto m = EvaluateRetrieval(*d, *truth);
  ASSERT_TRUE(m.ok());
  EXPECT_GT(m->recall_at_1, 0.8);
  std::printf("thumbnail, synthetic cloudy vs cloudy (half-frame shift): R@1 %.3f AUC %.3f\n",
              m->recall_at_1, m->auc_pr);
}

}  // namespace
}  // namespace topos::bench
