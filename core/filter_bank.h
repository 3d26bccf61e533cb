// FilterBank: the five spatial filters of the bubble descriptor's intensity
// block (thesis appendix A and B.2).
//
// The original filter files are lost, so the bank is designed here after the
// Cartesian and non-Cartesian gratings of Gallant's macaque V4 studies, and
// generated in code from formulas (deterministic: same size, same doubles).
// docs/filter_bank.md gives the full derivation; in short, on a size x size
// grid with centre index s = (size - 1) / 2, pixel offsets (x, y) from the
// centre (x = column, y = row), r = sqrt(x^2 + y^2), phi = atan2(y, x), and
// the design scaled with q = s / 14 (so size 29 means q = 1):
//
//   envelope  g(x, y) = exp(-r^2 / (2 sigma^2)),  sigma = 0.4 s
//   wavelength lambda = 8 q pixels
//   0 cartesian_vertical    p = cos(2 pi x / lambda)          (vertical bars)
//   1 cartesian_horizontal  p = cos(2 pi y / lambda)          (horizontal bars)
//   2 concentric            p = cos(2 pi r / lambda)          (rings about the centre)
//   3 radial                p = cos(4 phi), p(0, 0) = 0       (pinwheel, 8 spokes)
//   4 hyperbolic            p = cos(2 pi sqrt(|x y|) / (lambda / sqrt 2))
//
//   kernel k = g * (p - mu), mu = sum(g p) / sum(g)   (zero mean, same window)
//   then scaled so that sum |k| = 1.
//
// Every kernel is even in x and in y (computed on one quadrant and mirrored,
// so the symmetry is exact in floating point). Hence correlation equals
// convolution, the row- vs column-major ambiguity of the original filter
// files cannot arise, the concentric centre is exactly the kernel centre, and
// the fast bubble path (core/bubble_descriptor.cc) may fold the four
// quadrants of a kernel before contracting.
//
// The response of a filter to an image in [0, 1] lies in [m, M] with
// m = sum of the negative coefficients and M = sum of the positive ones; the
// descriptor maps it to [0, 1] by (r - m) / (M - m). The original applied
// that formula to the kernel instead, which turned every filter into a box
// blur; here it is applied to the response.
//
// Thread-safety: a FilterBank is immutable after Create; share it freely.
#ifndef TOPOS_CORE_FILTER_BANK_H_
#define TOPOS_CORE_FILTER_BANK_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "opencv2/core.hpp"

namespace topos {

// The kernel size at the default working width of 640 pixels.
inline constexpr int kDefaultFilterSize = 29;

// The odd kernel size for a working width: 29 at 640, scaled proportionally
// (half-size rounded to the nearest integer), at least 3.
int FilterSizeForWorkingWidth(int working_width);

struct SpatialFilter {
  std::string name;
  // size x size, CV_64F, correlation kernel (cv::filter2D semantics,
  // anchor at the centre).
  cv::Mat kernel;
  // Sum of the negative / positive coefficients: the least / greatest
  // response to an image in [0, 1].
  double min_response = 0.0;
  double max_response = 0.0;

  // (response - min_response) / (max_response - min_response), in [0, 1]
  // for a response to an image in [0, 1].
  double Normalize(double response) const {
    return (response - min_response) / (max_response - min_response);
  }
};

class FilterBank {
 public:
  // Generates the five filters at `size` (odd, 3..255). INVALID_ARGUMENT
  // naming `size` otherwise.
  static absl::StatusOr<FilterBank> Create(int size = kDefaultFilterSize);

  int size() const { return size_; }
  // (size - 1) / 2: the border a padded image needs.
  int half_size() const { return (size_ - 1) / 2; }
  const std::vector<SpatialFilter>& filters() const { return filters_; }

 private:
  FilterBank(int size, std::vector<SpatialFilter> filters)
      : size_(size), filters_(std::move(filters)) {}

  int size_;
  std::vector<SpatialFilter> filters_;
};

}  // namespace topos

#endif  // TOPOS_CORE_FILTER_BANK_H_
