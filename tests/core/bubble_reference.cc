#include "tests/core/bubble_reference.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <numbers>

#include "core/illumination.h"
#include "opencv2/imgproc.hpp"

namespace topos::testing {

namespace {

[[noreturn]] void Fail(const char* what) {
  std::cerr << "bubble reference: " << what << "\n";
  std::abort();
}

int AngleDegrees(int index, int length, double focal_length_px) {
  const double offset = index - (length / 2 - 1);
  return static_cast<int>(
      std::floor(std::atan2(offset, focal_length_px) * 180.0 / std::numbers::pi));
}

// Mean of `values` (CV_64FC1) per (pan, tilt) cell, pixel by pixel, on a
// 360 x 360 grid of integer degrees as the original's reduceBubble.
ReferenceSurface ReduceBubble(const cv::Mat& values, double focal_length_px) {
  std::vector<double> sums(360 * 360, 0.0);
  std::vector<int> counts(360 * 360, 0);
  for (int i = 0; i < values.rows; ++i) {
    const int tilt = AngleDegrees(i, values.rows, focal_length_px);
    for (int j = 0; j < values.cols; ++j) {
      const int pan = AngleDegrees(j, values.cols, focal_length_px);
      const int cell = 360 * (pan + 180) + (tilt + 180);
      sums[cell] += values.at<double>(i, j);
      ++counts[cell];
    }
  }
  ReferenceSurface surface;
  for (int cell = 0; cell < 360 * 360; ++cell) {
    if (counts[cell] > 0) surface[{cell / 360 - 180, cell % 360 - 180}] = sums[cell] / counts[cell];
  }
  return surface;
}

uint8_t HueCode(int h, int s, int v, const BubbleDescriptorOptions& options) {
  if (v < options.val_lower) return 0;
  if (s < options.sat_lower) return v < 128 ? 1 : (v < options.val_upper ? 254 : 255);
  return static_cast<uint8_t>(h + 38);
}

void Append(const std::vector<double>& invariants, std::vector<float>* descriptor) {
  for (double value : invariants) descriptor->push_back(static_cast<float>(value));
}

}  // namespace

std::vector<double> ReferenceInvariants(const ReferenceSurface& surface) {
  constexpr double kDegree = std::numbers::pi / 180.0;
  std::vector<double> invariants;
  for (int h1 = 0; h1 < 10; ++h1) {
    for (int h2 = 0; h2 < 10; ++h2) {
      double a = 0, b = 0, c = 0, d = 0;
      for (const auto& [cell, value] : surface) {
        const double pan = cell.first * kDegree;
        const double tilt = cell.second * kDegree;
        const double rho = value + 1.0;
        a += 4 * rho * std::cos(h1 * pan) * std::cos(h2 * tilt);
        b += 4 * rho * std::sin(h1 * pan) * std::cos(h2 * tilt);
        c += 4 * rho * std::cos(h1 * pan) * std::sin(h2 * tilt);
        d += 4 * rho * std::sin(h1 * pan) * std::sin(h2 * tilt);
      }
      invariants.push_back(std::log1p(a * a + b * b + c * c + d * d));
    }
  }
  return invariants;
}

FrameFeatures ReferenceFromIlluminated(const BubbleDescriptorOptions& options,
                                       const FilterBank& bank, const cv::Mat& illuminated,
                                       const cv::Mat& working_frame) {
  if (illuminated.size() != working_frame.size()) Fail("size mismatch");
  if (working_frame.type() != CV_8UC3 && working_frame.type() != CV_8UC1) Fail("frame type");
  const double focal = options.focal_length_px * working_frame.cols / options.reference_width;

  FrameFeatures features;
  // Filter bubbles.
  cv::Mat grey32;
  if (illuminated.type() == CV_32FC3) {
    cv::cvtColor(illuminated, grey32, cv::COLOR_BGR2GRAY);
  } else if (illuminated.type() == CV_32FC1) {
    grey32 = illuminated;
  } else {
    Fail("illuminated type");
  }
  cv::Mat grey;
  grey32.convertTo(grey, CV_64F);
  for (const SpatialFilter& filter : bank.filters()) {
    cv::Mat response;
    cv::filter2D(grey, response, CV_64F, filter.kernel, cv::Point(-1, -1), 0.0,
                 cv::BORDER_REFLECT_101);
    cv::Mat normalised(response.size(), CV_64F);
    for (int i = 0; i < response.rows; ++i) {
      for (int j = 0; j < response.cols; ++j) {
        normalised.at<double>(i, j) = (response.at<double>(i, j) - filter.min_response) /
                                      (filter.max_response - filter.min_response);
      }
    }
    Append(ReferenceInvariants(ReduceBubble(normalised, focal)), &features.descriptor);
  }

  // Hue bubble.
  cv::Mat hue_bgr;
  features.has_hue = true;
  if (illuminated.channels() == 3) {
    illuminated.convertTo(hue_bgr, CV_8U, 255.0);
  } else if (options.single_channel_hue == SingleChannelHue::kFrameHue) {
    if (working_frame.channels() == 1) {
      cv::cvtColor(working_frame, hue_bgr, cv::COLOR_GRAY2BGR);
    } else {
      hue_bgr = working_frame;
    }
  } else {
    features.has_hue = false;
  }
  if (features.has_hue) {
    cv::Mat hsv;
    cv::cvtColor(hue_bgr, hsv, cv::COLOR_BGR2HSV);
    cv::Mat codes(hsv.size(), CV_64F);
    for (int i = 0; i < hsv.rows; ++i) {
      for (int j = 0; j < hsv.cols; ++j) {
        const cv::Vec3b px = hsv.at<cv::Vec3b>(i, j);
        codes.at<double>(i, j) = HueCode(px[0], px[1], px[2], options) / 255.0;
      }
    }
    Append(ReferenceInvariants(ReduceBubble(codes, focal)), &features.descriptor);
  } else {
    features.descriptor.resize(kBubbleDescriptorLength, 0.0f);
  }

  // Informativeness statistics from the frame's own V.
  cv::Mat frame_bgr;
  if (working_frame.channels() == 1) {
    cv::cvtColor(working_frame, frame_bgr, cv::COLOR_GRAY2BGR);
  } else {
    frame_bgr = working_frame;
  }
  cv::Mat frame_hsv;
  cv::cvtColor(frame_bgr, frame_hsv, cv::COLOR_BGR2HSV);
  cv::Mat value(frame_hsv.size(), CV_64F);
  for (int i = 0; i < frame_hsv.rows; ++i) {
    for (int j = 0; j < frame_hsv.cols; ++j) {
      value.at<double>(i, j) = frame_hsv.at<cv::Vec3b>(i, j)[2] / 255.0;
    }
  }
  const ReferenceSurface value_surface = ReduceBubble(value, focal);
  double mean = 0;
  for (const auto& [cell, v] : value_surface) mean += v;
  mean /= value_surface.size();
  double variance = 0;
  for (const auto& [cell, v] : value_surface) variance += (v - mean) * (v - mean);
  variance /= value_surface.size();
  features.value_mean = static_cast<float>(mean);
  features.value_variance = static_cast<float>(variance);
  return features;
}

FrameFeatures ReferenceCompute(const BubbleDescriptorOptions& options, const FilterBank& bank,
                               const cv::Mat& frame) {
  cv::Mat working = frame;
  if (frame.cols > options.working_width) {
    const int height =
        std::max(1, static_cast<int>(std::lround(static_cast<double>(frame.rows) *
                                                 options.working_width / frame.cols)));
    cv::resize(frame, working, cv::Size(options.working_width, height), 0, 0, cv::INTER_AREA);
  }
  absl::StatusOr<cv::Mat> illuminated = ApplyIllumination(working, options.illumination);
  if (!illuminated.ok()) Fail("ApplyIllumination failed");
  return ReferenceFromIlluminated(options, bank, *illuminated, working);
}

}  // namespace topos::testing
