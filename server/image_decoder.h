// ImageDecoder: turns the pixels of a Frame (encoded JPEG/PNG or raw) into a
// cv::Mat for the descriptor, refusing anything malformed or too large
// before a byte is allocated for it.
//
// Encoded images: the dimensions are read from the JPEG SOF / PNG IHDR
// header by this code (not by OpenCV, whose default limits let a 100-byte
// header claim gigapixels), checked against the client's claim (when it
// makes one: a width or height of 0 means "the header's") and the pixel
// limit, and the file must be complete (JPEG ends with EOI, PNG with
// IEND: libjpeg otherwise decodes a truncated file into a partly grey image
// without an error). Only then does cv::imdecode run, inside try/catch.
// Grey files decode as grey (one channel), colour ones as BGR.
//
// Reduced-scale decode: when the caller says it shrinks frames to a working
// width (DecodeOptions), a JPEG at least twice that wide is decoded by
// libjpeg's scaled IDCT at 1/2, 1/4 or 1/8 (IMREAD_REDUCED_*: the largest n
// with width >= n * working width; the frame has ceil(w / n) x ceil(h / n)
// pixels) -- but only when that frame has the same working size
// (core/working_size.h) as the full one, so the descriptor sees a frame of
// the same geometry. Its pixels are not the full decode's area means: the
// descriptor differs within the tolerance tests/server/reduced_decode_test.cc
// measures on real frames. PNG has no scaled decode and is always decoded
// in full. Every check above is made on the file's full header size.
//
// Errors are INVALID_ARGUMENT (RESOURCE_EXHAUSTED for the pixel limit),
// made with FieldError, naming the field under `field_prefix`.
//
// Thread-safety: immutable; Decode* may be called from many threads.
#ifndef TOPOS_SERVER_IMAGE_DECODER_H_
#define TOPOS_SERVER_IMAGE_DECODER_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "core/image_header.h"
#include "opencv2/core.hpp"
#include "topos/v1/navigate.pb.h"

namespace topos::server {

using ::topos::ImageFormat;
using ::topos::ImageHeader;

// core/image_header.h's ReadImageHeader, with the error naming `field`.
absl::StatusOr<ImageHeader> ParseImageHeader(std::string_view data, const std::string& field);

// What the caller does with a decoded frame, so the decoder can do less.
struct DecodeOptions {
  // The caller shrinks frames wider than this to it (core/working_size.h,
  // INTER_AREA), as the map's descriptor does; 0: it uses the frame as it
  // is, and the decode is always full-size.
  int working_width = 0;
};

// The JPEG scale denominator (1, 2, 4 or 8) DecodeEncoded uses for a
// `width` x `height` JPEG under `options`; 1 = full size.
int ReducedDecodeScale(int64_t width, int64_t height, const DecodeOptions& options);

class ImageDecoder {
 public:
  // `max_pixels`: the largest width * height accepted.
  explicit ImageDecoder(int64_t max_pixels) : max_pixels_(max_pixels) {}

  // CV_8UC3 BGR or CV_8UC1 grey, as stored in the file; at the header's
  // size, or reduced by ReducedDecodeScale(header, options).
  absl::StatusOr<cv::Mat> DecodeEncoded(const topos::v1::EncodedImage& image,
                                        const std::string& field_prefix,
                                        const DecodeOptions& options = DecodeOptions()) const;

  // CV_8UC3 BGR (RGB8 is converted) or CV_8UC1 (MONO8); the data is copied.
  absl::StatusOr<cv::Mat> DecodeRaw(const topos::v1::RawImage& image,
                                    const std::string& field_prefix) const;

  int64_t max_pixels() const { return max_pixels_; }

 private:
  const int64_t max_pixels_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_IMAGE_DECODER_H_
