// Method names, option validation and the checked entry point; the methods
// themselves live in illumination_<method>.cc.
#include "core/illumination.h"

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/illumination_internal.h"
#include "opencv2/imgproc.hpp"

namespace topos {
namespace {

constexpr IlluminationMethod kAllMethods[] = {
    IlluminationMethod::kNone,     IlluminationMethod::kHistogramEqualization,
    IlluminationMethod::kGammaDct, IlluminationMethod::kCameraModel,
    IlluminationMethod::kWiener,   IlluminationMethod::kAdaptiveGamma,
};

// absl here is built without std::string_view aliasing, so StrCat needs its own.
absl::string_view AsAbsl(std::string_view s) { return absl::string_view(s.data(), s.size()); }

// Finite and strictly positive.
bool IsPositive(double x) { return std::isfinite(x) && x > 0.0; }

absl::Status InvalidOption(std::string_view field, double value, std::string_view rule) {
  return absl::InvalidArgumentError(absl::StrCat("IlluminationOptions.", AsAbsl(field), " = ",
                                                 value, ": must be ", AsAbsl(rule)));
}

absl::Status CheckFrame(const cv::Mat& frame) {
  if (frame.empty()) return absl::InvalidArgumentError("illumination: frame is empty");
  if (frame.dims != 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("illumination: frame must be 2-D, got ", frame.dims, " dimensions"));
  }
  if (frame.depth() != CV_8U) {
    return absl::InvalidArgumentError(
        absl::StrCat("illumination: frame depth must be 8-bit unsigned (CV_8U), got ",
                     cv::typeToString(frame.type())));
  }
  if (frame.channels() != 1 && frame.channels() != 3) {
    return absl::InvalidArgumentError(absl::StrCat(
        "illumination: frame must have 1 (grey) or 3 (BGR) channels, got ", frame.channels()));
  }
  return absl::OkStatus();
}

cv::Mat Dispatch(const cv::Mat& frame, const IlluminationOptions& options) {
  namespace internal = illumination_internal;
  // The single-channel methods read grey input directly; the colour ones
  // take grey as R = G = B.
  switch (options.method) {
    case IlluminationMethod::kCameraModel:
      return internal::ApplyCameraModel(frame, options);
    case IlluminationMethod::kWiener:
      return internal::ApplyWiener(frame, options);
    default:
      break;
  }
  cv::Mat bgr = frame;
  if (frame.channels() == 1) cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
  switch (options.method) {
    case IlluminationMethod::kNone:
      return internal::ApplyNone(bgr);
    case IlluminationMethod::kHistogramEqualization:
      return internal::ApplyHistogramEqualization(bgr);
    case IlluminationMethod::kGammaDct:
      return internal::ApplyGammaDct(bgr, options);
    case IlluminationMethod::kAdaptiveGamma:
      return internal::ApplyAdaptiveGamma(bgr, options);
    default:
      break;
  }
  CV_Error(cv::Error::StsBadArg, "unreachable: method validated before dispatch");
}

// Validates, then runs `body` with OpenCV's exceptions turned into a Status.
template <typename Result, typename Body>
Result RunChecked(const cv::Mat& frame, const IlluminationOptions& options, Body body) {
  TOPOS_RETURN_IF_ERROR(options.Validate());
  TOPOS_RETURN_IF_ERROR(CheckFrame(frame));
  try {
    return body();
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("illumination (",
                                            AsAbsl(IlluminationMethodName(options.method)),
                                            "): OpenCV error: ", e.what()));
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(
        absl::StrCat("illumination (", AsAbsl(IlluminationMethodName(options.method)),
                     "): out of memory for a ", frame.cols, "x", frame.rows, " frame"));
  }
}

}  // namespace

std::string_view IlluminationMethodName(IlluminationMethod method) {
  switch (method) {
    case IlluminationMethod::kNone:
      return "none";
    case IlluminationMethod::kHistogramEqualization:
      return "histogram_equalization";
    case IlluminationMethod::kGammaDct:
      return "gamma_dct";
    case IlluminationMethod::kCameraModel:
      return "camera_model";
    case IlluminationMethod::kWiener:
      return "wiener";
    case IlluminationMethod::kAdaptiveGamma:
      return "adaptive_gamma";
  }
  return "unknown";
}

absl::StatusOr<IlluminationMethod> ParseIlluminationMethod(std::string_view name) {
  for (IlluminationMethod method : kAllMethods) {
    if (IlluminationMethodName(method) == name) return method;
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown illumination method \"", AsAbsl(name),
      "\"; expected one of none, histogram_equalization, gamma_dct, camera_model, wiener, "
      "adaptive_gamma"));
}

bool IsSingleChannel(IlluminationMethod method) {
  return method == IlluminationMethod::kCameraModel || method == IlluminationMethod::kWiener;
}

absl::Status IlluminationOptions::Validate() const {
  bool known = false;
  for (IlluminationMethod m : kAllMethods) known = known || m == method;
  if (!known) {
    return absl::InvalidArgumentError(absl::StrCat(
        "IlluminationOptions.method = ", static_cast<int>(method), ": unknown method"));
  }
  if (!IsPositive(gdct_gamma)) return InvalidOption("gdct_gamma", gdct_gamma, "> 0");
  if (gdct_low_frequencies < 0 || gdct_low_frequencies > IlluminationOptions::kMaxLowFrequencies) {
    return InvalidOption("gdct_low_frequencies", gdct_low_frequencies,
                         absl::StrCat("in [0, ", IlluminationOptions::kMaxLowFrequencies, "]"));
  }
  if (!std::isfinite(gdct_low_frequency_scale) || gdct_low_frequency_scale < 0.0) {
    return InvalidOption("gdct_low_frequency_scale", gdct_low_frequency_scale, ">= 0");
  }
  if (!IsPositive(gdct_mean) || gdct_mean > 1.0) {
    return InvalidOption("gdct_mean", gdct_mean, "in (0, 1]");
  }
  if (!std::isfinite(camera_alpha) || camera_alpha < 0.0 || camera_alpha > 1.0) {
    return InvalidOption("camera_alpha", camera_alpha, "in [0, 1]");
  }
  if (!IsPositive(wiener_zeta)) return InvalidOption("wiener_zeta", wiener_zeta, "> 0");
  if (!IsPositive(ag_gamma0)) return InvalidOption("ag_gamma0", ag_gamma0, "> 0");
  if (!std::isfinite(ag_delta_gamma) || !IsPositive(ag_gamma0 + 255.0 * ag_delta_gamma)) {
    return InvalidOption("ag_delta_gamma", ag_delta_gamma,
                         "finite with ag_gamma0 + 255 * ag_delta_gamma > 0");
  }
  if (ag_neighbourhood_radius < 0 ||
      ag_neighbourhood_radius > IlluminationOptions::kMaxNeighbourhoodRadius) {
    return InvalidOption(
        "ag_neighbourhood_radius", ag_neighbourhood_radius,
        absl::StrCat("in [0, ", IlluminationOptions::kMaxNeighbourhoodRadius, "]"));
  }
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> ApplyIllumination(const cv::Mat& frame,
                                          const IlluminationOptions& options) {
  return RunChecked<absl::StatusOr<cv::Mat>>(frame, options,
                                             [&]() -> cv::Mat { return Dispatch(frame, options); });
}

void PlanesOfIlluminated(const cv::Mat& illuminated, IlluminatedPlanes* out) {
  if (illuminated.channels() == 3) {
    cv::cvtColor(illuminated, out->grey, cv::COLOR_BGR2GRAY);
    illuminated.convertTo(out->colour8, CV_8U, 255.0);
  } else {
    illuminated.copyTo(out->grey);
    out->colour8.release();
  }
}

absl::Status ApplyIlluminationPlanes(const cv::Mat& frame, const IlluminationOptions& options,
                                     IlluminatedPlanes* out) {
  namespace internal = illumination_internal;
  return RunChecked<absl::Status>(frame, options, [&] {
    if (options.method == IlluminationMethod::kGammaDct ||
        options.method == IlluminationMethod::kAdaptiveGamma) {
      cv::Mat bgr = frame;
      if (frame.channels() == 1) cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
      internal::ReplaceValuePlanes(bgr,
                                   options.method == IlluminationMethod::kGammaDct
                                       ? internal::GammaDctValue(bgr, options)
                                       : internal::AdaptiveGammaValue(bgr, options),
                                   out);
      return absl::OkStatus();
    }
    const cv::Mat illuminated = Dispatch(frame, options);
    if (illuminated.channels() == 1) {
      out->grey = illuminated;  // a fresh image: nothing else holds it
      out->colour8.release();
    } else {
      PlanesOfIlluminated(illuminated, out);
    }
    return absl::OkStatus();
  });
}

}  // namespace topos
