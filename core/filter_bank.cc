#include "core/filter_bank.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/frame_features.h"

namespace topos {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// The grating pattern p(x, y) of one filter, before windowing.
using Pattern = std::function<double(double x, double y)>;

struct FilterDesign {
  const char* name;
  Pattern pattern;
};

std::vector<FilterDesign> Designs(double wavelength) {
  const double hyperbolic_wavelength = wavelength / std::numbers::sqrt2;
  return {
      {"cartesian_vertical", [=](double x, double) { return std::cos(kTwoPi * x / wavelength); }},
      {"cartesian_horizontal", [=](double, double y) { return std::cos(kTwoPi * y / wavelength); }},
      {"concentric",
       [=](double x, double y) { return std::cos(kTwoPi * std::hypot(x, y) / wavelength); }},
      // The angle is undefined at the centre; 0 there keeps the pinwheel
      // from favouring any spoke.
      {"radial",
       [](double x, double y) {
         return (x == 0.0 && y == 0.0) ? 0.0 : std::cos(4.0 * std::atan2(y, x));
       }},
      {"hyperbolic",
       [=](double x, double y) {
         return std::cos(kTwoPi * std::sqrt(std::abs(x * y)) / hyperbolic_wavelength);
       }},
  };
}

// Windows `pattern` with `envelope_sigma`, makes it zero-mean under the same
// window and scales it to unit L1 norm. Computed on the quadrant x, y >= 0
// and mirrored, so the kernel is exactly even in both axes.
cv::Mat MakeKernel(int size, double envelope_sigma, const Pattern& pattern) {
  const int s = (size - 1) / 2;
  cv::Mat window(size, size, CV_64F);
  cv::Mat grating(size, size, CV_64F);
  for (int dy = 0; dy <= s; ++dy) {
    for (int dx = 0; dx <= s; ++dx) {
      const double g = std::exp(-(dx * dx + dy * dy) / (2.0 * envelope_sigma * envelope_sigma));
      const double p = pattern(dx, dy);
      for (int row : {s - dy, s + dy}) {
        for (int col : {s - dx, s + dx}) {
          window.at<double>(row, col) = g;
          grating.at<double>(row, col) = p;
        }
      }
    }
  }
  const double mean = cv::sum(window.mul(grating))[0] / cv::sum(window)[0];
  cv::Mat kernel = window.mul(grating - mean);
  // Re-mirror after the arithmetic so no rounding breaks the symmetry.
  for (int dy = 0; dy <= s; ++dy) {
    for (int dx = 0; dx <= s; ++dx) {
      const double k = kernel.at<double>(s + dy, s + dx);
      kernel.at<double>(s - dy, s - dx) = k;
      kernel.at<double>(s - dy, s + dx) = k;
      kernel.at<double>(s + dy, s - dx) = k;
    }
  }
  // A pattern that vanishes on the whole grid leaves 0/0 here; Create
  // rejects the resulting NaNs.
  kernel /= cv::norm(kernel, cv::NORM_L1);
  return kernel;
}

}  // namespace

int FilterSizeForWorkingWidth(int working_width) {
  const int half =
      static_cast<int>(std::lround((kDefaultFilterSize - 1) / 2.0 * working_width / 640.0));
  return 2 * std::max(half, 1) + 1;
}

absl::StatusOr<FilterBank> FilterBank::Create(int size) {
  if (size < 3 || size > 255 || size % 2 == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("filter bank: size must be odd and in [3, 255], got ", size));
  }
  const int s = (size - 1) / 2;
  const double scale = s / 14.0;
  const double envelope_sigma = 0.4 * s;
  std::vector<SpatialFilter> filters;
  for (const FilterDesign& design : Designs(8.0 * scale)) {
    SpatialFilter filter;
    filter.name = design.name;
    filter.kernel = MakeKernel(size, envelope_sigma, design.pattern);
    if (!cv::checkRange(filter.kernel)) {
      return absl::InternalError(
          absl::StrCat("filter bank: filter ", design.name, " degenerates at size ", size));
    }
    for (auto it = filter.kernel.begin<double>(); it != filter.kernel.end<double>(); ++it) {
      (*it < 0.0 ? filter.min_response : filter.max_response) += *it;
    }
    filters.push_back(std::move(filter));
  }
  static_assert(kBubbleFilterCount == 5, "the filter bank designs five filters");
  return FilterBank(size, std::move(filters));
}

}  // namespace topos
