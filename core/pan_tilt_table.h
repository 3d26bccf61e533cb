// PanTiltTable: which bubble cell every pixel of a W x H frame falls in
// (thesis appendix A and B.2.3; the original ROS code's lookup tables),
// plus the pan/tilt harmonic
// basis the double-Fourier step needs for those cells.
//
// A pixel column j looks in the pan direction
//   pan(j)  = floor(deg(atan2(j - (W/2 - 1), f)))
// and a pixel row i in the tilt direction
//   tilt(i) = floor(deg(atan2(i - (H/2 - 1), f)))
// (W/2 and H/2 are integer halves, f the focal length in pixels). Pan grows
// left to right and tilt top to bottom. The original truncated toward zero,
// which made bin 0 twice as wide as every other bin (it collected both -0.x
// and +0.x degrees); floor gives every integer degree the same angular width.
//
// Both angles are monotonic in the pixel index, so every integer pan degree
// that occurs is a contiguous range of columns and every tilt degree a
// contiguous range of rows: a bubble cell is a rectangle, and every cell in
// the table holds at least one pixel by construction. Degrees are kept signed
// (-89..89); the original added 360 to negative ones, which changes no
// cos/sin of an integer harmonic.
//
// Thread-safety: a PanTiltTable is immutable once built; share it freely.
// PanTiltTableCache is internally synchronised.
#ifndef TOPOS_CORE_PAN_TILT_TABLE_H_
#define TOPOS_CORE_PAN_TILT_TABLE_H_

#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"

namespace topos {

// Number of harmonics per angle (H1 + 1 = H2 + 1 = 10, thesis appendix A).
inline constexpr int kPanTiltHarmonics = 10;

// cos/sin of h * angle for h = 0..kPanTiltHarmonics-1 over a list of integer
// degrees; used by the double-Fourier step (core/bubble_invariants.h).
struct HarmonicBasis {
  // kPanTiltHarmonics x n_pan: (h, p) = cos / sin(h * pan_degrees[p] rad).
  Eigen::MatrixXd pan_cos;
  Eigen::MatrixXd pan_sin;
  // n_tilt x kPanTiltHarmonics: (t, h) = cos / sin(h * tilt_degrees[t] rad).
  Eigen::MatrixXd tilt_cos;
  Eigen::MatrixXd tilt_sin;
};

// Builds the basis for arbitrary integer degrees (any sign, any order).
HarmonicBasis MakeHarmonicBasis(const std::vector<int>& pan_degrees,
                                const std::vector<int>& tilt_degrees);

struct PanTiltTable {
  int width = 0;
  int height = 0;
  double focal_length_px = 0.0;

  // The distinct pan degrees, left to right, and where each one's columns
  // begin: pan bin p covers columns [pan_begin[p], pan_begin[p + 1]).
  // pan_begin has pan_degrees.size() + 1 entries, the last equal to width.
  std::vector<int> pan_degrees;
  std::vector<int> pan_begin;
  // Likewise for rows: tilt bin t covers rows [tilt_begin[t], tilt_begin[t + 1]).
  std::vector<int> tilt_degrees;
  std::vector<int> tilt_begin;

  HarmonicBasis basis;

  int pan_bins() const { return static_cast<int>(pan_degrees.size()); }
  int tilt_bins() const { return static_cast<int>(tilt_degrees.size()); }
  int cells() const { return pan_bins() * tilt_bins(); }
};

// Pan or tilt angle in integer degrees of pixel index `index` along an axis
// of `length` pixels (the formula above, with floor).
int PixelAngleDegrees(int index, int length, double focal_length_px);

// Builds the table. INVALID_ARGUMENT if width or height < 1 or the focal
// length is not a finite positive number.
absl::StatusOr<PanTiltTable> BuildPanTiltTable(int width, int height, double focal_length_px);

// A bounded cache of tables keyed by (width, height, focal length), so a
// stream of same-sized frames builds its table once (thesis B.2.3). When it
// holds `capacity` tables the oldest is evicted: frames of ever-new sizes
// cost a rebuild each but never grow memory without bound.
class PanTiltTableCache {
 public:
  explicit PanTiltTableCache(size_t capacity = 16) : capacity_(capacity) {}
  PanTiltTableCache(const PanTiltTableCache&) = delete;
  PanTiltTableCache& operator=(const PanTiltTableCache&) = delete;

  // The table for this geometry, built on first use. Errors as BuildPanTiltTable.
  absl::StatusOr<std::shared_ptr<const PanTiltTable>> Get(int width, int height,
                                                          double focal_length_px) const;

 private:
  const size_t capacity_;
  mutable absl::Mutex mutex_;
  // Insertion order, oldest first; small, so a linear search is fine.
  mutable std::vector<std::shared_ptr<const PanTiltTable>> tables_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace topos

#endif  // TOPOS_CORE_PAN_TILT_TABLE_H_
