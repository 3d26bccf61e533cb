// GCC 12 reports false -Wmaybe-uninitialized inside its AVX-512 intrinsics when
// Eigen vectorises its reductions with -march=native; the warning is not
// about this code.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "core/bubble_descriptor.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "core/area_resize.h"
#include "core/bubble_cell_means.h"
#include "core/bubble_invariants.h"
#include "core/illumination_simd.h"
#include "core/working_size.h"
#include "opencv2/imgproc.hpp"

namespace topos {

namespace {

using illumination_internal::kSimdBytes;
using illumination_internal::WidenToInt;

// Bump whenever the output of the same options changes (formulas, filters,
// gating): stored descriptors with another fingerprint are not comparable.
constexpr uint64_t kAlgorithmVersion = 1;

class Fnv1a64 {
 public:
  void Bytes(const void* data, size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < size; ++i) {
      hash_ ^= bytes[i];
      hash_ *= 0x100000001b3ULL;
    }
  }
  void Int(int64_t value) { Bytes(&value, sizeof(value)); }
  void Double(double value) { Bytes(&value, sizeof(value)); }
  void String(std::string_view value) {
    Int(static_cast<int64_t>(value.size()));
    Bytes(value.data(), value.size());
  }
  uint64_t hash() const { return hash_; }

 private:
  uint64_t hash_ = 0xcbf29ce484222325ULL;
};

uint64_t Fingerprint(const BubbleDescriptorOptions& options, const FilterBank& bank) {
  Fnv1a64 h;
  h.String("bubble");
  h.Int(static_cast<int64_t>(kAlgorithmVersion));
  const IlluminationOptions& il = options.illumination;
  h.Int(static_cast<int>(il.method));
  h.Double(il.gdct_gamma);
  h.Int(il.gdct_low_frequencies);
  h.Double(il.gdct_low_frequency_scale);
  h.Double(il.gdct_mean);
  h.Double(il.camera_alpha);
  h.Double(il.wiener_zeta);
  h.Double(il.ag_gamma0);
  h.Double(il.ag_delta_gamma);
  h.Int(il.ag_neighbourhood_radius);
  h.Double(options.focal_length_px);
  h.Int(options.reference_width);
  h.Int(options.working_width);
  h.Int(options.val_lower);
  h.Int(options.val_upper);
  h.Int(options.sat_lower);
  h.Int(static_cast<int>(options.single_channel_hue));
  // Hashed only when on, so the thesis descriptor keeps its fingerprint.
  if (options.gradient_block) {
    h.String("gradient_block");
    h.Int(GradientBlock::kWidth);
    h.Int(GradientBlock::kHeight);
    h.Int(GradientBlock::kCellSize);
    h.Int(GradientBlock::kBins);
  }
  h.Int(bank.size());
  for (const SpatialFilter& filter : bank.filters()) {
    h.String(filter.name);
    for (auto it = filter.kernel.begin<double>(); it != filter.kernel.end<double>(); ++it) {
      h.Double(*it);
    }
  }
  return h.hash();
}

absl::Status CheckFrame(const cv::Mat& frame, const char* what) {
  if (frame.empty()) return absl::InvalidArgumentError(absl::StrCat(what, " is empty"));
  if (frame.type() != CV_8UC3 && frame.type() != CV_8UC1) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " must be CV_8UC3 (BGR) or CV_8UC1 (grey), got ", frame.channels(),
                     " channel(s) of depth ", frame.depth()));
  }
  return absl::OkStatus();
}

// True when every value of a CV_32F image is in [0, 1] (NaN is not).
// Eigen's vectorised reductions (a NaN anywhere makes the row sum NaN);
// cv::checkRange costs ~10 times more.
bool AllInUnitInterval(const cv::Mat& image) {
  const int n = image.cols * image.channels();
  for (int i = 0; i < image.rows; ++i) {
    const Eigen::Map<const Eigen::ArrayXf> row(image.ptr<float>(i), n);
    if (!std::isfinite(row.sum()) || !(row.minCoeff() >= 0.0f) ||
        !(row.maxCoeff() <= 1.0f + 1e-6f)) {
      return false;
    }
  }
  return true;
}

// Per-thread scratch, reused from frame to frame: fresh multi-megabyte
// buffers cost more in page faults than the arithmetic on them.
struct Scratch {
  cv::Mat hsv;
};

// Cell means of per-pixel 8-bit values, straight from the rows: the cells
// tile the frame, so the rows of one tilt bin are added into per-column sums
// (element-wise, vectorised) and only then cut into pan segments, once per
// tilt bin. That replaces a full-frame value image plus its integral image.
// `row_values(y, buffer)` returns row y's values (0..255), either a pointer
// into the frame or `buffer` (width bytes) filled by it. Sums are exact
// integers, so the means equal the integral-image route bit for bit.
template <typename RowValues>
Eigen::MatrixXd CellMeansOfRows(const PanTiltTable& table, int width, RowValues row_values,
                                double divisor) {
  const int n_pan = table.pan_bins();
  const int n_tilt = table.tilt_bins();
  thread_local std::vector<uint8_t> buffer;
  thread_local std::vector<uint32_t> column_sums;
  buffer.resize(width);
  Eigen::MatrixXd means(n_pan, n_tilt);
  for (int t = 0; t < n_tilt; ++t) {
    column_sums.assign(width, 0);
    uint32_t* sums = column_sums.data();
    for (int y = table.tilt_begin[t]; y < table.tilt_begin[t + 1]; ++y) {
      const uint8_t* values = row_values(y, buffer.data());
      int x = 0;
      for (; x + kSimdBytes <= width; x += kSimdBytes) {
        cv::v_int32x4 wide[4];
        WidenToInt(cv::v_load(values + x), wide);
        for (int k = 0; k < 4; ++k) {
          uint32_t* at = sums + x + 4 * k;
          cv::v_store(at, cv::v_load(at) + cv::v_reinterpret_as_u32(wide[k]));
        }
      }
      for (; x < width; ++x) sums[x] += values[x];
    }
    const int rows = table.tilt_begin[t + 1] - table.tilt_begin[t];
    for (int p = 0; p < n_pan; ++p) {
      const int c0 = table.pan_begin[p];
      const int c1 = table.pan_begin[p + 1];
      uint64_t sum = 0;
      for (int c = c0; c < c1; ++c) sum += sums[c];
      means(p, t) = static_cast<double>(sum) / (static_cast<double>(rows) * (c1 - c0) * divisor);
    }
  }
  return means;
}

// Cell means (over 255) of V of HSV, i.e. max(B, G, R), of an 8-bit frame,
// computed row by row without splitting the frame into planes.
Eigen::MatrixXd ValueCellMeans(const cv::Mat& frame, const PanTiltTable& table) {
  const int width = frame.cols;
  if (frame.channels() == 1) {
    return CellMeansOfRows(
        table, width, [&](int y, uint8_t*) { return frame.ptr<uint8_t>(y); }, 255.0);
  }
  return CellMeansOfRows(
      table, width,
      [&](int y, uint8_t* out) -> const uint8_t* {
        const uint8_t* bgr = frame.ptr<uint8_t>(y);
        int x = 0;
        for (; x + kSimdBytes <= width; x += kSimdBytes) {
          cv::v_uint8x16 b, g, r;
          cv::v_load_deinterleave(bgr + 3 * x, b, g, r);
          cv::v_store(out + x, cv::v_max(cv::v_max(b, g), r));
        }
        for (; x < width; ++x) {
          out[x] = std::max(std::max(bgr[3 * x], bgr[3 * x + 1]), bgr[3 * x + 2]);
        }
        return out;
      },
      255.0);
}

// Cell means (over 255) of GatedHueCode of every pixel of an 8-bit BGR or
// grey image. The HSV conversion stays OpenCV's (its integer hue rounding is
// the definition the reference uses); the gating is done 16 pixels at a time
// with compares and selects, fused into the per-row summation instead of
// seven whole-image passes. A grey pixel has H = S = 0 and V = its value, so
// grey input skips the conversion and gates V through a 256-entry table.
Eigen::MatrixXd HueCellMeans(const cv::Mat& bgr_or_grey, const BubbleDescriptorOptions& options,
                             const PanTiltTable& table, Scratch& scratch) {
  const int width = bgr_or_grey.cols;
  if (bgr_or_grey.channels() == 1) {
    uint8_t grey_code[256];
    for (int v = 0; v < 256; ++v)
      grey_code[v] = GatedHueCode(0, 0, static_cast<uint8_t>(v), options);
    return CellMeansOfRows(
        table, width,
        [&](int y, uint8_t* out) -> const uint8_t* {
          const uint8_t* value = bgr_or_grey.ptr<uint8_t>(y);
          for (int x = 0; x < width; ++x) out[x] = grey_code[value[x]];
          return out;
        },
        255.0);
  }
  cv::cvtColor(bgr_or_grey, scratch.hsv, cv::COLOR_BGR2HSV);
  const auto splat = [](int value) { return cv::v_setall_u8(static_cast<uint8_t>(value)); };
  const cv::v_uint8x16 val_lower = splat(options.val_lower), sat_lower = splat(options.sat_lower),
                       val_upper = splat(options.val_upper), half = splat(128);
  const cv::v_uint8x16 zero = splat(0), one = splat(1), light = splat(254), white = splat(255),
                       hue_offset = splat(38);
  return CellMeansOfRows(
      table, width,
      [&](int y, uint8_t* out) -> const uint8_t* {
        const uint8_t* hsv = scratch.hsv.ptr<uint8_t>(y);
        int x = 0;
        for (; x + kSimdBytes <= width; x += kSimdBytes) {
          cv::v_uint8x16 h, s, v;
          cv::v_load_deinterleave(hsv + 3 * x, h, s, v);
          // GatedHueCode, branch by branch from the innermost out.
          const cv::v_uint8x16 achromatic =
              cv::v_select(v < half, one, cv::v_select(v < val_upper, light, white));
          const cv::v_uint8x16 code = cv::v_select(s < sat_lower, achromatic, h + hue_offset);
          cv::v_store(out + x, cv::v_select(v < val_lower, zero, code));
        }
        for (; x < width; ++x)
          out[x] = GatedHueCode(hsv[3 * x], hsv[3 * x + 1], hsv[3 * x + 2], options);
        return out;
      },
      255.0);
}

}  // namespace

uint8_t GatedHueCode(uint8_t hue, uint8_t saturation, uint8_t value,
                     const BubbleDescriptorOptions& options) {
  if (value < options.val_lower) return 0;
  if (saturation < options.sat_lower) {
    if (value < 128) return 1;
    return value < options.val_upper ? 254 : 255;
  }
  return static_cast<uint8_t>(hue + 38);
}

namespace {

// The ranges of BubbleDescriptorOptions' camera fields (as map.proto's
// CameraGeometry documents them). The focal length is 0.1..5 reference
// widths, a horizontal field of view of 11.4 to 157 degrees: outside it a
// frame spans a degree or two of pan or tilt and every frame would fail
// (1e308 once passed). Working widths stop at 4096, a 181-pixel filter
// bank (FilterSizeForWorkingWidth); banks stop at 255, which 5829 passes.
constexpr double kMinFocalWidths = 0.1;
constexpr double kMaxFocalWidths = 5.0;
constexpr int kMaxReferenceWidth = 65536;
constexpr int kMinWorkingWidth = 16;
constexpr int kMaxWorkingWidth = 4096;

}  // namespace

absl::Status BubbleDescriptorOptions::Validate() const {
  TOPOS_RETURN_IF_ERROR(illumination.Validate());
  if (reference_width < 1 || reference_width > kMaxReferenceWidth) {
    return absl::InvalidArgumentError(absl::StrCat("reference_width must be in [1, ",
                                                   kMaxReferenceWidth, "], got ", reference_width));
  }
  if (!std::isfinite(focal_length_px) || focal_length_px < kMinFocalWidths * reference_width ||
      focal_length_px > kMaxFocalWidths * reference_width) {
    return absl::InvalidArgumentError(absl::StrCat(
        "focal_length_px must be in [", kMinFocalWidths * reference_width, ", ",
        kMaxFocalWidths * reference_width, "] (", kMinFocalWidths, " to ", kMaxFocalWidths,
        " times reference_width ", reference_width, "), got ", focal_length_px));
  }
  if (working_width < kMinWorkingWidth || working_width > kMaxWorkingWidth) {
    return absl::InvalidArgumentError(absl::StrCat("working_width must be in [", kMinWorkingWidth,
                                                   ", ", kMaxWorkingWidth, "], got ",
                                                   working_width));
  }
  for (const auto& [name, value] : {std::pair<const char*, int>{"val_lower", val_lower},
                                    {"val_upper", val_upper},
                                    {"sat_lower", sat_lower}}) {
    if (value < 0 || value > 255) {
      return absl::InvalidArgumentError(absl::StrCat(name, " must be in [0, 255], got ", value));
    }
  }
  if (val_lower > val_upper) {
    return absl::InvalidArgumentError(
        absl::StrCat("val_lower (", val_lower, ") must not exceed val_upper (", val_upper, ")"));
  }
  if (single_channel_hue != SingleChannelHue::kFrameHue &&
      single_channel_hue != SingleChannelHue::kNone) {
    return absl::InvalidArgumentError(absl::StrCat("single_channel_hue has unknown value ",
                                                   static_cast<int>(single_channel_hue)));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<BubbleDescriptor>> BubbleDescriptor::Create(
    const BubbleDescriptorOptions& options) {
  TOPOS_RETURN_IF_ERROR(options.Validate());
  TOPOS_ASSIGN_OR_RETURN(FilterBank bank,
                         FilterBank::Create(FilterSizeForWorkingWidth(options.working_width)));
  return std::unique_ptr<BubbleDescriptor>(new BubbleDescriptor(options, std::move(bank)));
}

BubbleDescriptor::BubbleDescriptor(const BubbleDescriptorOptions& options, FilterBank filter_bank)
    : options_(options),
      filter_bank_(std::move(filter_bank)),
      fingerprint_(Fingerprint(options_, filter_bank_)) {}

double BubbleDescriptor::FocalLengthForWidth(int width) const {
  return options_.focal_length_px * width / options_.reference_width;
}

absl::StatusOr<cv::Mat> BubbleDescriptor::ToWorkingSize(const cv::Mat& frame) const {
  TOPOS_RETURN_IF_ERROR(CheckFrame(frame, "frame"));
  if (frame.cols <= options_.working_width) return frame;
  cv::Mat resized;
  try {
    ResizeArea(frame, WorkingSize(frame.size(), options_.working_width), resized);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("resizing the frame failed: ", e.what()));
  }
  return resized;
}

absl::Status BubbleDescriptor::Compute(const cv::Mat& frame, FrameFeatures* out) const {
  TOPOS_ASSIGN_OR_RETURN(cv::Mat working, ToWorkingSize(frame));
  // Per-thread, reused from frame to frame (see Scratch).
  thread_local IlluminatedPlanes planes;
  TOPOS_RETURN_IF_ERROR(ApplyIlluminationPlanes(working, options_.illumination, &planes));
  return ComputeChecked(planes, working, out);
}

absl::Status BubbleDescriptor::ComputeFromIlluminated(const cv::Mat& illuminated,
                                                      const cv::Mat& working_frame,
                                                      FrameFeatures* out) const {
  TOPOS_RETURN_IF_ERROR(CheckFrame(working_frame, "working_frame"));
  if (illuminated.type() != CV_32FC3 && illuminated.type() != CV_32FC1) {
    return absl::InvalidArgumentError(
        absl::StrCat("illuminated image must be CV_32FC3 or CV_32FC1, got ", illuminated.channels(),
                     " channel(s) of depth ", illuminated.depth()));
  }
  if (illuminated.size() != working_frame.size()) {
    return absl::InvalidArgumentError(absl::StrCat("illuminated image is ", illuminated.cols, "x",
                                                   illuminated.rows, " but working_frame is ",
                                                   working_frame.cols, "x", working_frame.rows));
  }
  if (!AllInUnitInterval(illuminated)) {
    return absl::InvalidArgumentError("illuminated image has values outside [0, 1] or NaN");
  }
  IlluminatedPlanes planes;
  try {
    PlanesOfIlluminated(illuminated, &planes);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("bubble descriptor: OpenCV failed: ", e.what()));
  }
  return ComputeChecked(planes, working_frame, out);
}

absl::Status BubbleDescriptor::ComputeChecked(const IlluminatedPlanes& planes,
                                              const cv::Mat& working_frame,
                                              FrameFeatures* out) const {
  const int width = working_frame.cols;
  const int height = working_frame.rows;
  TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<const PanTiltTable> table,
                         tables_.Get(width, height, FocalLengthForWidth(width)));
  FrameFeatures features;
  features.descriptor.assign(length(), 0.0f);
  thread_local Scratch scratch;
  try {
    const std::vector<Eigen::MatrixXd> filter_means =
        FilterCellMeans(planes.grey, filter_bank_, *table);
    for (int f = 0; f < kBubbleFilterCount; ++f) {
      ComputeBubbleInvariants(
          table->basis, filter_means[f],
          features.descriptor.data() + kIntensityBlockBegin + f * kBubbleBlockLength);
    }

    cv::Mat hue_source;
    if (!planes.colour8.empty()) {
      hue_source = planes.colour8;
    } else if (options_.single_channel_hue == SingleChannelHue::kFrameHue) {
      hue_source = working_frame;
    }
    features.has_hue = !hue_source.empty();
    if (features.has_hue) {
      ComputeBubbleInvariants(table->basis, HueCellMeans(hue_source, options_, *table, scratch),
                              features.descriptor.data() + kHueBlockBegin);
    }

    if (options_.gradient_block) {
      TOPOS_RETURN_IF_ERROR(gradient_block_.Compute(
          planes.grey, std::span<float>(features.descriptor.data() + kGradientBlockBegin,
                                        kGradientBlockLength)));
    }

    const Eigen::MatrixXd value_means = ValueCellMeans(working_frame, *table);
    const double mean = value_means.mean();
    features.value_mean = static_cast<float>(mean);
    features.value_variance = static_cast<float>((value_means.array() - mean).square().mean());
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("bubble descriptor: OpenCV failed: ", e.what()));
  }
  *out = std::move(features);
  return absl::OkStatus();
}

}  // namespace topos
