// WorkingSize: the size a camera frame is described at — the descriptor's
// step 1 (core/bubble_descriptor.h): a frame wider than the working width is
// shrunk to it, its height in proportion (rounded, at least 1); a narrower
// one is used as it is.
//
// One definition for the descriptor and for the server's decoder, which
// decodes a wide JPEG at reduced scale only when the reduced frame has the
// same working size (server/image_decoder.h).
//
// Pure function; thread-safe.
#ifndef TOPOS_CORE_WORKING_SIZE_H_
#define TOPOS_CORE_WORKING_SIZE_H_

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "opencv2/core.hpp"

namespace topos {

// `frame` is positive on both axes; `working_width` too.
inline cv::Size WorkingSize(cv::Size frame, int working_width) {
  if (frame.width <= working_width) return frame;
  const int height = std::max(1, static_cast<int>(std::lround(static_cast<double>(frame.height) *
                                                              working_width / frame.width)));
  return cv::Size(working_width, height);
}

}  // namespace topos

#endif  // TOPOS_CORE_WORKING_SIZE_H_
