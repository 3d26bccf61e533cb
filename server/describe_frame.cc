#include "server/describe_frame.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "base/field_status.h"
#include "base/stopwatch.h"

namespace topos::server {

absl::StatusOr<FrameFeatures> DescribeFrame(const topos::v1::Frame& frame,
                                            const DescriptorExtractor& extractor,
                                            const ImageDecoder& decoder,
                                            const DecodeOptions& decode_options,
                                            const std::string& field, ServerMetrics* metrics) {
  FrameFeatures features;
  if (frame.has_precomputed_descriptor()) {
    const topos::v1::Descriptor& d = frame.precomputed_descriptor();
    if (d.config_fingerprint() != extractor.fingerprint()) {
      return InvalidField(field + ".precomputed_descriptor.config_fingerprint",
                          absl::StrFormat("is %016x; the map's descriptors have %016x",
                                          d.config_fingerprint(), extractor.fingerprint()));
    }
    features.descriptor.assign(d.values().begin(), d.values().end());
    features.value_mean = d.value_mean();
    features.value_variance = d.value_variance();
    features.has_hue = d.has_hue();
    if (absl::Status valid = ValidateFrameFeatures(features, extractor.length()); !valid.ok()) {
      // FrameFeatures.descriptor is Descriptor.values; the other names agree.
      const std::string core_field = FieldOf(valid);
      return InvalidField(absl::StrCat(field, ".precomputed_descriptor.",
                                       core_field == "descriptor" ? "values" : core_field),
                          std::string(valid.message()));
    }
    return features;
  }
  const Stopwatch decode;
  absl::StatusOr<cv::Mat> pixels;
  if (frame.has_encoded_image()) {
    pixels = decoder.DecodeEncoded(frame.encoded_image(), field + ".encoded_image", decode_options);
  } else if (frame.has_raw_image()) {
    pixels = decoder.DecodeRaw(frame.raw_image(), field + ".raw_image");
  } else {
    return InvalidField(field + ".content",
                        "one of encoded_image, raw_image or precomputed_descriptor is required");
  }
  if (!pixels.ok()) return pixels.status();
  if (metrics != nullptr) metrics->ObserveStage(Stage::kDecode, decode.seconds());
  const Stopwatch describe;
  absl::Status computed;
  try {
    computed = extractor.Compute(*pixels, &features);
  } catch (const cv::Exception& e) {
    computed = absl::InvalidArgumentError(absl::StrCat("descriptor failed: ", e.what()));
  }
  if (!computed.ok()) return InvalidField(field, std::string(computed.message()));
  if (metrics != nullptr) metrics->ObserveStage(Stage::kDescriptor, describe.seconds());
  return features;
}

}  // namespace topos::server
