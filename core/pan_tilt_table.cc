#include "core/pan_tilt_table.h"

#include <cmath>
#include <numbers>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace topos {

namespace {

constexpr double kDegreesToRadians = std::numbers::pi / 180.0;

// Splits 0..length-1 into runs of equal angle. Writes the distinct degrees and
// the first index of each run, plus a final entry equal to `length`.
void BuildAxis(int length, double focal_length_px, std::vector<int>* degrees,
               std::vector<int>* begin) {
  degrees->clear();
  begin->clear();
  for (int index = 0; index < length; ++index) {
    const int degree = PixelAngleDegrees(index, length, focal_length_px);
    if (degrees->empty() || degree != degrees->back()) {
      degrees->push_back(degree);
      begin->push_back(index);
    }
  }
  begin->push_back(length);
}

}  // namespace

int PixelAngleDegrees(int index, int length, double focal_length_px) {
  const double offset = static_cast<double>(index) - static_cast<double>(length / 2 - 1);
  return static_cast<int>(std::floor(std::atan2(offset, focal_length_px) / kDegreesToRadians));
}

HarmonicBasis MakeHarmonicBasis(const std::vector<int>& pan_degrees,
                                const std::vector<int>& tilt_degrees) {
  HarmonicBasis basis;
  const int n_pan = static_cast<int>(pan_degrees.size());
  const int n_tilt = static_cast<int>(tilt_degrees.size());
  basis.pan_cos.resize(kPanTiltHarmonics, n_pan);
  basis.pan_sin.resize(kPanTiltHarmonics, n_pan);
  basis.tilt_cos.resize(n_tilt, kPanTiltHarmonics);
  basis.tilt_sin.resize(n_tilt, kPanTiltHarmonics);
  for (int h = 0; h < kPanTiltHarmonics; ++h) {
    for (int p = 0; p < n_pan; ++p) {
      const double angle = h * pan_degrees[p] * kDegreesToRadians;
      basis.pan_cos(h, p) = std::cos(angle);
      basis.pan_sin(h, p) = std::sin(angle);
    }
    for (int t = 0; t < n_tilt; ++t) {
      const double angle = h * tilt_degrees[t] * kDegreesToRadians;
      basis.tilt_cos(t, h) = std::cos(angle);
      basis.tilt_sin(t, h) = std::sin(angle);
    }
  }
  return basis;
}

absl::StatusOr<PanTiltTable> BuildPanTiltTable(int width, int height, double focal_length_px) {
  if (width < 1 || height < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("pan/tilt table: frame size must be at least 1x1, got ", width, "x", height));
  }
  if (!std::isfinite(focal_length_px) || focal_length_px <= 0.0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "pan/tilt table: focal_length_px must be finite and > 0, got ", focal_length_px));
  }
  PanTiltTable table;
  table.width = width;
  table.height = height;
  table.focal_length_px = focal_length_px;
  BuildAxis(width, focal_length_px, &table.pan_degrees, &table.pan_begin);
  BuildAxis(height, focal_length_px, &table.tilt_degrees, &table.tilt_begin);
  table.basis = MakeHarmonicBasis(table.pan_degrees, table.tilt_degrees);
  return table;
}

absl::StatusOr<std::shared_ptr<const PanTiltTable>> PanTiltTableCache::Get(
    int width, int height, double focal_length_px) const {
  {
    absl::MutexLock lock(&mutex_);
    for (const auto& table : tables_) {
      if (table->width == width && table->height == height &&
          table->focal_length_px == focal_length_px) {
        return table;
      }
    }
  }
  // Build outside the lock: two threads may build the same table once each,
  // which is harmless and keeps other geometries from waiting.
  absl::StatusOr<PanTiltTable> built = BuildPanTiltTable(width, height, focal_length_px);
  if (!built.ok()) return built.status();
  auto table = std::make_shared<const PanTiltTable>(*std::move(built));
  absl::MutexLock lock(&mutex_);
  for (const auto& existing : tables_) {
    if (existing->width == width && existing->height == height &&
        existing->focal_length_px == focal_length_px) {
      return existing;
    }
  }
  if (capacity_ > 0 && tables_.size() >= capacity_) tables_.erase(tables_.begin());
  if (capacity_ > 0) tables_.push_back(table);
  return table;
}

}  // namespace topos
