// DescriptorNormalizer: per-dimension standardisation (z-score) of bubble
// descriptors, learned from a set of reference descriptors (e.g. the frames
// of a map's own traversal), with optional selection of dimensions.
//
// Why: the raw descriptor is log1p of harmonic energies; the DC harmonic
// dominates every intensity block, so χ² between different places is tiny
// and retrieval is decided by the hue block (docs/evaluation/tuning-experiments.md).
// Standardising each dimension by its spread over the reference frames gives
// every harmonic an equal say; Euclidean or cosine distance then compares the
// standardised vectors.
//
// This is an evaluation-time ("beyond the thesis") option: nothing in the
// server uses it by default.
//
// Thread-safety: immutable after Fit; const methods may be called from any
// number of threads.
#ifndef TOPOS_CORE_DESCRIPTOR_NORMALIZER_H_
#define TOPOS_CORE_DESCRIPTOR_NORMALIZER_H_

#include <span>
#include <vector>

#include "absl/status/statusor.h"

namespace topos {

struct DescriptorNormalizerOptions {
  // Keep the hue block (dimensions kHueBlockBegin..). Grey frames have an
  // all-zero hue block, so dropping it helps colour-vs-grey matching.
  bool use_hue = true;
  // Drop harmonics with h_pan + h_tilt < min_harmonic_order in every block:
  // 0 keeps all, 1 drops DC, 2 also drops the first harmonics.
  int min_harmonic_order = 0;
  // Before anything else, standardise each 100-value block of every
  // descriptor by that block's own mean and spread (per frame): removes a
  // frame-wide gain/offset of a filter's energies, e.g. night vs day contrast.
  bool standardize_blocks_per_frame = false;
  // A dimension whose reference standard deviation is below this is dropped
  // (it carries no information about the references and would divide by ~0).
  double min_standard_deviation = 1e-9;
};

class DescriptorNormalizer {
 public:
  // Learns the mean and standard deviation of every kept dimension over
  // `references` (each of kBubbleDescriptorLength values). INVALID_ARGUMENT
  // for fewer than two references, a wrong length, a non-finite value, or a
  // negative option; FAILED_PRECONDITION when no dimension is left.
  static absl::StatusOr<DescriptorNormalizer> Fit(const std::vector<std::vector<float>>& references,
                                                  const DescriptorNormalizerOptions& options = {});

  // The standardised kept dimensions of `descriptor`, (x - mean) / sd.
  // INVALID_ARGUMENT for a wrong length.
  absl::StatusOr<std::vector<float>> Apply(std::span<const float> descriptor) const;

  // A normaliser with the same kept dimensions and the statistics of
  // `descriptors` instead (e.g. standardising a traversal by its own
  // statistics). A kept dimension constant over `descriptors` maps to 0.
  // INVALID_ARGUMENT as for Fit.
  absl::StatusOr<DescriptorNormalizer> Refit(
      const std::vector<std::vector<float>>& descriptors) const;

  // Number of values Apply returns.
  int output_length() const { return static_cast<int>(kept_.size()); }

 private:
  DescriptorNormalizer() = default;
  static absl::Status Validate(const std::vector<std::vector<float>>& descriptors);
  // Mean and 1/sd of source dimension d over `descriptors` (1/sd = 0 when
  // sd <= min_sd).
  static void Statistics(const std::vector<std::vector<float>>& descriptors, int d, double min_sd,
                         double* mean, double* inverse_sd);
  std::vector<int> kept_;  // source dimension of each output value
  std::vector<double> mean_, inverse_sd_;
  double min_sd_ = 0;
  bool standardize_blocks_ = false;
};

// Euclidean distance between equal-length vectors (CHECK on mismatch).
double EuclideanDistance(std::span<const float> x, std::span<const float> y);
// 1 - cos(x, y); 1 when either vector is zero (CHECK on length mismatch).
double CosineDistance(std::span<const float> x, std::span<const float> y);

}  // namespace topos

#endif  // TOPOS_CORE_DESCRIPTOR_NORMALIZER_H_
