#include "core/filter_bank.h"

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "opencv2/imgproc.hpp"

namespace topos {
namespace {

FilterBank MakeBank(int size = kDefaultFilterSize) {
  absl::StatusOr<FilterBank> bank = FilterBank::Create(size);
  EXPECT_TRUE(bank.ok()) << bank.status();
  return *std::move(bank);
}

const SpatialFilter& Find(const FilterBank& bank, const std::string& name) {
  for (const SpatialFilter& filter : bank.filters()) {
    if (filter.name == name) return filter;
  }
  ADD_FAILURE() << "no filter " << name;
  return bank.filters().front();
}

double MeanNormalisedResponse(const SpatialFilter& filter, const cv::Mat& image) {
  cv::Mat response;
  cv::filter2D(image, response, CV_64F, filter.kernel, cv::Point(-1, -1), 0,
               cv::BORDER_REFLECT_101);
  return filter.Normalize(cv::mean(response)[0]);
}

// Energy of the response: how strongly a filter reacts to a pattern.
double ResponseEnergy(const SpatialFilter& filter, const cv::Mat& image) {
  cv::Mat response;
  cv::filter2D(image, response, CV_64F, filter.kernel, cv::Point(-1, -1), 0,
               cv::BORDER_REFLECT_101);
  return cv::norm(response, cv::NORM_L2SQR) / response.total();
}

cv::Mat Stripes(bool vertical, double wavelength) {
  cv::Mat image(120, 120, CV_64F);
  for (int i = 0; i < image.rows; ++i) {
    for (int j = 0; j < image.cols; ++j) {
      const double t = vertical ? j : i;
      image.at<double>(i, j) = 0.5 + 0.5 * std::cos(2 * std::numbers::pi * t / wavelength);
    }
  }
  return image;
}

TEST(FilterBankTest, FiveNamedFiltersOfTheRequestedSize) {
  const FilterBank bank = MakeBank();
  ASSERT_EQ(bank.filters().size(), 5u);
  EXPECT_EQ(bank.size(), 29);
  EXPECT_EQ(bank.half_size(), 14);
  const std::vector<std::string> names = {"cartesian_vertical", "cartesian_horizontal",
                                          "concentric", "radial", "hyperbolic"};
  for (size_t f = 0; f < names.size(); ++f) {
    EXPECT_EQ(bank.filters()[f].name, names[f]);
    EXPECT_EQ(bank.filters()[f].kernel.size(), cv::Size(29, 29));
    EXPECT_EQ(bank.filters()[f].kernel.type(), CV_64F);
  }
}

TEST(FilterBankTest, ZeroMeanUnitL1ExactlyEvenAndBoundsAreTheSignedSums) {
  for (int size : {3, 15, 29, 57}) {
    const FilterBank bank = MakeBank(size);
    const int s = bank.half_size();
    for (const SpatialFilter& filter : bank.filters()) {
      SCOPED_TRACE(filter.name + " size " + std::to_string(size));
      const cv::Mat& k = filter.kernel;
      EXPECT_NEAR(cv::sum(k)[0], 0.0, 1e-12);
      EXPECT_NEAR(cv::norm(k, cv::NORM_L1), 1.0, 1e-12);
      EXPECT_NEAR(filter.min_response, -0.5, 1e-12);
      EXPECT_NEAR(filter.max_response, 0.5, 1e-12);
      for (int dy = 0; dy <= s; ++dy) {
        for (int dx = 0; dx <= s; ++dx) {
          const double v = k.at<double>(s + dy, s + dx);
          ASSERT_EQ(k.at<double>(s - dy, s + dx), v);
          ASSERT_EQ(k.at<double>(s + dy, s - dx), v);
          ASSERT_EQ(k.at<double>(s - dy, s - dx), v);
        }
      }
    }
  }
}

TEST(FilterBankTest, DeterministicAndDistinct) {
  const FilterBank a = MakeBank();
  const FilterBank b = MakeBank();
  for (size_t f = 0; f < a.filters().size(); ++f) {
    EXPECT_EQ(cv::norm(a.filters()[f].kernel, b.filters()[f].kernel, cv::NORM_INF), 0.0);
    for (size_t g = f + 1; g < a.filters().size(); ++g) {
      // Unit-L2 correlation between two different filters stays well below 1.
      const cv::Mat& kf = a.filters()[f].kernel;
      const cv::Mat& kg = a.filters()[g].kernel;
      const double cosine = kf.dot(kg) / (cv::norm(kf) * cv::norm(kg));
      EXPECT_LT(std::abs(cosine), 0.8) << a.filters()[f].name << " vs " << a.filters()[g].name;
    }
  }
}

TEST(FilterBankTest, ResponsesNormaliseIntoTheUnitIntervalAndAreNotABoxBlur) {
  const FilterBank bank = MakeBank();
  cv::Mat noise(200, 200, CV_64F);
  cv::RNG rng(3);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
  for (const SpatialFilter& filter : bank.filters()) {
    SCOPED_TRACE(filter.name);
    cv::Mat response;
    cv::filter2D(noise, response, CV_64F, filter.kernel, cv::Point(-1, -1), 0,
                 cv::BORDER_REFLECT_101);
    double lo, hi;
    cv::minMaxLoc(response, &lo, &hi);
    EXPECT_GE(filter.Normalize(lo), 0.0);
    EXPECT_LE(filter.Normalize(hi), 1.0);
    // A box blur would tell black from white; a zero-mean filter maps every
    // constant image to the same mid value.
    EXPECT_NEAR(MeanNormalisedResponse(filter, cv::Mat(50, 50, CV_64F, cv::Scalar(0.0))), 0.5,
                1e-12);
    EXPECT_NEAR(MeanNormalisedResponse(filter, cv::Mat(50, 50, CV_64F, cv::Scalar(1.0))), 0.5,
                1e-12);
  }
}

TEST(FilterBankTest, CartesianFiltersAreOriented) {
  const FilterBank bank = MakeBank();
  const SpatialFilter& vertical = Find(bank, "cartesian_vertical");
  const SpatialFilter& horizontal = Find(bank, "cartesian_horizontal");
  const cv::Mat vertical_bars = Stripes(/*vertical=*/true, 8.0);
  const cv::Mat horizontal_bars = Stripes(/*vertical=*/false, 8.0);
  EXPECT_GT(ResponseEnergy(vertical, vertical_bars),
            50 * ResponseEnergy(vertical, horizontal_bars));
  EXPECT_GT(ResponseEnergy(horizontal, horizontal_bars),
            50 * ResponseEnergy(horizontal, vertical_bars));
}

TEST(FilterBankTest, ConcentricFilterIsCentredOnTheKernelCentre) {
  const FilterBank bank = MakeBank();
  const cv::Mat& k = Find(bank, "concentric").kernel;
  cv::Point max_at;
  cv::minMaxLoc(k, nullptr, nullptr, nullptr, &max_at);
  EXPECT_EQ(max_at, cv::Point(14, 14));
  // Radially symmetric up to the lattice: equal at equal radii on the axes
  // and diagonal swaps.
  EXPECT_EQ(k.at<double>(14, 20), k.at<double>(20, 14));
  EXPECT_EQ(k.at<double>(10, 17), k.at<double>(17, 10));
}

TEST(FilterBankTest, SizeScalesWithTheWorkingWidth) {
  EXPECT_EQ(FilterSizeForWorkingWidth(640), 29);
  EXPECT_EQ(FilterSizeForWorkingWidth(320), 15);
  EXPECT_EQ(FilterSizeForWorkingWidth(1280), 57);
  EXPECT_EQ(FilterSizeForWorkingWidth(16), 3);
  for (int width : {17, 100, 333, 641, 8192}) EXPECT_EQ(FilterSizeForWorkingWidth(width) % 2, 1);
}

TEST(FilterBankTest, RejectsBadSizes) {
  for (int size : {-1, 0, 1, 2, 28, 257}) {
    absl::StatusOr<FilterBank> bank = FilterBank::Create(size);
    ASSERT_FALSE(bank.ok()) << size;
    EXPECT_EQ(bank.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(bank.status().message().find("size"), std::string::npos);
  }
}

}  // namespace
}  // namespace topos
