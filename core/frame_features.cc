#include "core/frame_features.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "base/field_status.h"

namespace topos {

absl::Status ValidateFrameFeatures(const FrameFeatures& features, int descriptor_length) {
  auto invalid = [](const char* field, const std::string& message) {
    return WithFieldPath(absl::InvalidArgumentError(message), field);
  };
  if (features.descriptor.size() != static_cast<size_t>(descriptor_length)) {
    return invalid("descriptor", absl::StrCat("descriptor has ", features.descriptor.size(),
                                              " values, expected ", descriptor_length));
  }
  for (size_t i = 0; i < features.descriptor.size(); ++i) {
    const float v = features.descriptor[i];
    if (!IsDescriptorValue(v)) {
      return invalid("descriptor",
                     absl::StrCat("descriptor[", i, "] = ", v, ", must be finite and in [0, ",
                                  kMaxDescriptorValue, "]"));
    }
  }
  if (!std::isfinite(features.value_mean)) {
    return invalid("value_mean",
                   absl::StrCat("value_mean = ", features.value_mean, ", must be finite"));
  }
  if (!std::isfinite(features.value_variance)) {
    return invalid("value_variance",
                   absl::StrCat("value_variance = ", features.value_variance, ", must be finite"));
  }
  return absl::OkStatus();
}

}  // namespace topos
