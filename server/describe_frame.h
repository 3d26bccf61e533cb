// DescribeFrame: the perception stage of the server — a Frame's content
// (an encoded image, raw pixels, or a precomputed descriptor) to the
// FrameFeatures the map's extractor defines, for Navigate and Recognize
// alike.
//
// Images are decoded by ImageDecoder (which refuses anything malformed or
// too large; with `decode_options`, the map's working width, a wide JPEG is decoded
// at reduced scale) and described by the map's DescriptorExtractor; a precomputed
// descriptor must carry the extractor's fingerprint and pass the frame
// checks of core (ValidateFrameFeatures).
//
// A pure function over its arguments; thread-safe.
#ifndef TOPOS_SERVER_DESCRIBE_FRAME_H_
#define TOPOS_SERVER_DESCRIBE_FRAME_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/descriptor_extractor.h"
#include "core/frame_features.h"
#include "server/image_decoder.h"
#include "server/metrics.h"
#include "topos/v1/navigate.pb.h"

namespace topos::server {

// The features of `frame`. INVALID_ARGUMENT / RESOURCE_EXHAUSTED naming the
// field under `field` (e.g. "frame" or "frames[3]"). Decode and descriptor
// times go to `metrics` unless it is null.
absl::StatusOr<FrameFeatures> DescribeFrame(const topos::v1::Frame& frame,
                                            const DescriptorExtractor& extractor,
                                            const ImageDecoder& decoder,
                                            const DecodeOptions& decode_options,
                                            const std::string& field, ServerMetrics* metrics);

}  // namespace topos::server

#endif  // TOPOS_SERVER_DESCRIBE_FRAME_H_
