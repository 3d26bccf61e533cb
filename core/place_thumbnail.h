// Place thumbnails: the one small JPEG the server keeps per learned place
// (topos.v1.Place.thumbnail_jpeg, stored as RECORD_KIND_THUMBNAIL), so a
// person looking at a map (topos-client view) sees what each place looks
// like without the robot's frames; topos-client view makes the same from a
// robot's own frames for places the server has none of.
//
// A thumbnail fits in kThumbnailMaxSide x kThumbnailMaxSide pixels (aspect
// kept, never enlarged) and is at most kThumbnailMaxBytes: quality steps
// down from 80 until it fits. A JPEG is decoded at the smallest libjpeg DCT
// scale (1/2, 1/4, 1/8) that still covers the thumbnail, so making one from a
// 640x480 frame decodes 160x120 pixels, not 307,200.
//
// Pure functions; thread-safe.
#ifndef TOPOS_CORE_PLACE_THUMBNAIL_H_
#define TOPOS_CORE_PLACE_THUMBNAIL_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace topos {

inline constexpr int kThumbnailMaxSide = 96;
inline constexpr int kThumbnailMaxBytes = 8 * 1024;

// The thumbnail of `encoded`, a JPEG or PNG frame as a robot sent it. No
// pixel limit is applied here: the server calls it on frames its
// ImageDecoder accepted (size checked against the limit).
// INVALID_ARGUMENT when it does not decode; INTERNAL when no quality fits
// the byte bound (not seen at 96 px).
absl::StatusOr<std::string> MakeThumbnailJpeg(std::string_view encoded);

}  // namespace topos

#endif  // TOPOS_CORE_PLACE_THUMBNAIL_H_
