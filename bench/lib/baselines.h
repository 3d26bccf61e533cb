// Peer baselines for frame-level place recognition, built only from OpenCV,
// so every table can put the bubble descriptor next to well-known methods:
//
//   * "thumbnail": a SeqSLAM-style single-frame descriptor (Milford & Wyeth
//     2012, without the sequence search): grey, resized to 64 x 32,
//     patch-normalised in 8 x 8 blocks (zero mean, unit variance per block);
//     distance = sum of absolute differences.
//   * "orb": cv::ORB (500 features) + brute-force Hamming matching with
//     Lowe's ratio test (0.8); similarity = number of good matches.
//
// Both produce a query x reference matrix for retrieval_metrics.h.
//
// Plain functions; thread-safe (each call allocates its own state).
#ifndef TOPOS_BENCH_LIB_BASELINES_H_
#define TOPOS_BENCH_LIB_BASELINES_H_

#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "opencv2/core.hpp"

namespace topos::bench {

struct ThumbnailOptions {
  int width = 64;
  int height = 32;
  int patch = 8;  // block side; must divide width and height

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

// The patch-normalised thumbnail of `frame` (CV_8UC1 grey or CV_8UC3 BGR):
// CV_32FC1, height x width. A flat block (zero variance) becomes all zeros.
// INVALID_ARGUMENT for an empty frame, another type, or bad options.
absl::StatusOr<cv::Mat> PatchNormalizedThumbnail(const cv::Mat& frame,
                                                 const ThumbnailOptions& options = {});

// Sum of absolute differences between every query and reference thumbnail:
// CV_32FC1, queries.size() x references.size() (lower = more similar).
// INVALID_ARGUMENT for an empty list or thumbnails of different sizes.
absl::StatusOr<cv::Mat> ThumbnailDistanceMatrix(const std::vector<cv::Mat>& queries,
                                                const std::vector<cv::Mat>& references);

struct OrbOptions {
  int features = 500;
  double ratio = 0.8;  // Lowe's ratio test: best < ratio * second best
  // Frames are resized to this width (aspect kept) before detection, so
  // traversals recorded at different resolutions are compared at one scale;
  // 0 keeps the frame's own size.
  int working_width = 640;

  absl::Status Validate() const;
};

// ORB binary descriptors of `frame` (CV_8UC1 or CV_8UC3): CV_8UC1, one
// 32-byte row per keypoint, possibly zero rows (a featureless frame).
absl::StatusOr<cv::Mat> OrbDescriptors(const cv::Mat& frame, const OrbOptions& options = {});

// Number of query descriptors whose nearest reference descriptor passes the
// ratio test, for every query x reference pair: CV_32FC1 (higher = more
// similar). Frames without descriptors score 0.
absl::StatusOr<cv::Mat> OrbSimilarityMatrix(const std::vector<cv::Mat>& queries,
                                            const std::vector<cv::Mat>& references,
                                            const OrbOptions& options = {});

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_BASELINES_H_
