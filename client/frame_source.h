// FrameSource: where a robot's camera frames come from (an image folder, a
// video file, a V4L2 device), as encoded JPEG/PNG bytes ready to send.
//
// Not thread-safe: one thread pulls frames from a source.
#ifndef TOPOS_CLIENT_FRAME_SOURCE_H_
#define TOPOS_CLIENT_FRAME_SOURCE_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace topos::client {

// One frame, encoded.
struct EncodedFrame {
  std::string data;  // JPEG or PNG file bytes
  int width = 0;
  int height = 0;
  std::string label;  // file name or "frame N", for logs
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next frame; OUT_OF_RANGE at the end of the source, another error if
  // a frame cannot be read (the caller may skip it and go on).
  virtual absl::StatusOr<EncodedFrame> Next() = 0;
};

// The JPEG/PNG files of `dir` in name order, sent as they are (no
// re-encoding). NOT_FOUND if `dir` has none.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenImageFolder(const std::string& dir);

// A video file or a camera (`/dev/videoN` or a bare device number), through
// OpenCV's VideoCapture; frames are JPEG-encoded at `jpeg_quality`.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenVideo(const std::string& path_or_device,
                                                       int jpeg_quality);

}  // namespace topos::client

#endif  // TOPOS_CLIENT_FRAME_SOURCE_H_
