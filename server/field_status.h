// Errors that name the request field they are about.
//
// The field path ("frame.encoded_image.data") travels as a payload of the
// absl::Status, so layers that only pass errors on keep it, and the server
// copies it into FrameError.field. Thread-safe pure functions.
#ifndef TOPOS_SERVER_FIELD_STATUS_H_
#define TOPOS_SERVER_FIELD_STATUS_H_

#include <string>

#include "absl/status/status.h"

namespace topos::server {

// A status with `code` whose message starts with the field path, and which
// carries the path as a payload.
absl::Status FieldError(absl::StatusCode code, const std::string& field,
                        const std::string& message);

inline absl::Status InvalidField(const std::string& field, const std::string& message) {
  return FieldError(absl::StatusCode::kInvalidArgument, field, message);
}

// The field path of a status made by FieldError, or "".
std::string FieldOf(const absl::Status& status);

}  // namespace topos::server

#endif  // TOPOS_SERVER_FIELD_STATUS_H_
