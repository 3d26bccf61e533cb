// DescriptorExtractor: turns one camera frame into a holistic descriptor.
//
// The interface lets other descriptors be compared and combined later; the
// bubble descriptor (core/bubble_descriptor.h) is the default.
//
// Thread-safety: implementations are immutable after construction, and
// Compute() is const and safe to call from many threads at once.
#ifndef TOPOS_CORE_DESCRIPTOR_EXTRACTOR_H_
#define TOPOS_CORE_DESCRIPTOR_EXTRACTOR_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "core/frame_features.h"
#include "opencv2/core.hpp"

namespace topos {

class DescriptorExtractor {
 public:
  virtual ~DescriptorExtractor() = default;

  // Short stable name, e.g. "bubble".
  virtual std::string name() const = 0;

  // Number of values Compute() writes.
  virtual int length() const = 0;

  // A stable 64-bit hash of every setting that changes the output (method,
  // parameters, filter bank, geometry). Two extractors with equal
  // fingerprints produce comparable descriptors.
  virtual uint64_t fingerprint() const = 0;

  // Computes the features of `frame` (CV_8UC3 BGR or CV_8UC1 grey).
  // INVALID_ARGUMENT on an empty frame or an unsupported type; `out` is
  // untouched on error.
  virtual absl::Status Compute(const cv::Mat& frame, FrameFeatures* out) const = 0;
};

}  // namespace topos

#endif  // TOPOS_CORE_DESCRIPTOR_EXTRACTOR_H_
