#include "bench/lib/baselines.h"

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "opencv2/features2d.hpp"
#include "opencv2/imgproc.hpp"

namespace topos::bench {
namespace {

absl::StatusOr<cv::Mat> ToGrey(const cv::Mat& frame) {
  if (frame.empty()) return absl::InvalidArgumentError("frame is empty");
  if (frame.depth() != CV_8U || (frame.channels() != 1 && frame.channels() != 3)) {
    return absl::InvalidArgumentError("frame must be CV_8UC1 or CV_8UC3");
  }
  if (frame.channels() == 1) return frame;
  cv::Mat grey;
  cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

}  // namespace

absl::Status ThumbnailOptions::Validate() const {
  if (patch < 1) return absl::InvalidArgumentError(absl::StrCat("patch must be >= 1, got ", patch));
  if (width < 1 || width % patch != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("width must be a positive multiple of patch (", patch, "), got ", width));
  }
  if (height < 1 || height % patch != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("height must be a positive multiple of patch (", patch, "), got ", height));
  }
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> PatchNormalizedThumbnail(const cv::Mat& frame,
                                                 const ThumbnailOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  absl::StatusOr<cv::Mat> grey = ToGrey(frame);
  if (!grey.ok()) return grey.status();
  cv::Mat small;
  try {
    cv::resize(*grey, small, cv::Size(options.width, options.height), 0, 0, cv::INTER_AREA);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("cannot resize frame: ", e.what()));
  }
  cv::Mat thumb;
  small.convertTo(thumb, CV_32F);
  for (int y = 0; y < options.height; y += options.patch) {
    for (int x = 0; x < options.width; x += options.patch) {
      cv::Mat block = thumb(cv::Rect(x, y, options.patch, options.patch));
      cv::Scalar mean, stddev;
      cv::meanStdDev(block, mean, stddev);
      // A flat block carries no structure: zeros rather than 0/0.
      if (stddev[0] < 1e-6) {
        block.setTo(0.0f);
      } else {
        block.convertTo(block, CV_32F, 1.0 / stddev[0], -mean[0] / stddev[0]);
      }
    }
  }
  return thumb;
}

absl::StatusOr<cv::Mat> ThumbnailDistanceMatrix(const std::vector<cv::Mat>& queries,
                                                const std::vector<cv::Mat>& references) {
  if (queries.empty() || references.empty()) {
    return absl::InvalidArgumentError("thumbnail lists must not be empty");
  }
  const cv::Size size = queries.front().size();
  auto check = [&](const std::vector<cv::Mat>& list, const char* name) -> absl::Status {
    for (size_t i = 0; i < list.size(); ++i) {
      if (list[i].type() != CV_32FC1 || list[i].size() != size) {
        return absl::InvalidArgumentError(
            absl::StrCat(name, "[", i, "] is not a CV_32FC1 thumbnail of the first query's size"));
      }
    }
    return absl::OkStatus();
  };
  if (absl::Status s = check(queries, "queries"); !s.ok()) return s;
  if (absl::Status s = check(references, "references"); !s.ok()) return s;
  cv::Mat out(static_cast<int>(queries.size()), static_cast<int>(references.size()), CV_32F);
  for (size_t q = 0; q < queries.size(); ++q) {
    for (size_t r = 0; r < references.size(); ++r) {
      out.at<float>(static_cast<int>(q), static_cast<int>(r)) =
          static_cast<float>(cv::norm(queries[q], references[r], cv::NORM_L1));
    }
  }
  return out;
}

absl::Status OrbOptions::Validate() const {
  if (features < 1) {
    return absl::InvalidArgumentError(absl::StrCat("features must be >= 1, got ", features));
  }
  if (!(ratio > 0.0 && ratio <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("ratio must be in (0, 1], got ", ratio));
  }
  if (working_width < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("working_width must be >= 0, got ", working_width));
  }
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> OrbDescriptors(const cv::Mat& frame, const OrbOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  absl::StatusOr<cv::Mat> grey = ToGrey(frame);
  if (!grey.ok()) return grey.status();
  try {
    cv::Mat image = *grey;
    if (options.working_width > 0 && image.cols != options.working_width) {
      const int height = std::max(
          1,
          static_cast<int>(std::lround(image.rows * double(options.working_width) / image.cols)));
      cv::resize(image, image, cv::Size(options.working_width, height), 0, 0, cv::INTER_AREA);
    }
    cv::Ptr<cv::ORB> orb = cv::ORB::create(options.features);
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat descriptors;
    orb->detectAndCompute(image, cv::noArray(), keypoints, descriptors);
    if (descriptors.empty()) return cv::Mat(0, 32, CV_8UC1);
    return descriptors;
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("ORB failed: ", e.what()));
  }
}

absl::StatusOr<cv::Mat> OrbSimilarityMatrix(const std::vector<cv::Mat>& queries,
                                            const std::vector<cv::Mat>& references,
                                            const OrbOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (queries.empty() || references.empty()) {
    return absl::InvalidArgumentError("descriptor lists must not be empty");
  }
  for (const auto* list : {&queries, &references}) {
    for (size_t i = 0; i < list->size(); ++i) {
      const cv::Mat& d = (*list)[i];
      if (d.rows > 0 && (d.type() != CV_8UC1 || d.cols != 32)) {
        return absl::InvalidArgumentError(absl::StrCat(list == &queries ? "queries" : "references",
                                                       "[", i, "] is not an ORB descriptor set"));
      }
    }
  }
  cv::Mat out =
      cv::Mat::zeros(static_cast<int>(queries.size()), static_cast<int>(references.size()), CV_32F);
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  try {
    for (size_t q = 0; q < queries.size(); ++q) {
      if (queries[q].rows == 0) continue;
      for (size_t r = 0; r < references.size(); ++r) {
        // The ratio test needs a second-best neighbour.
        if (references[r].rows < 2) continue;
        std::vector<std::vector<cv::DMatch>> knn;
        matcher.knnMatch(queries[q], references[r], knn, 2);
        int good = 0;
        for (const auto& pair : knn) {
          if (pair.size() == 2 && pair[0].distance < options.ratio * pair[1].distance) ++good;
        }
        out.at<float>(static_cast<int>(q), static_cast<int>(r)) = static_cast<float>(good);
      }
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("ORB matching failed: ", e.what()));
  }
  return out;
}

}  // namespace topos::bench
