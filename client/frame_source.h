// FrameSource: where a robot's camera frames come from — an image folder, a
// video file or network stream (anything cv::VideoCapture opens: a file,
// http://, rtsp://), or a V4L2 camera.
//
// A folder's frames come as their file bytes (sent as they are unless the
// caller resizes them); video and camera frames come as pixels. Either way
// FrameEncoder (client/frame_encoder.h) turns a frame into what is sent.
//
// Not thread-safe: one thread pulls frames from a source.
#ifndef TOPOS_CLIENT_FRAME_SOURCE_H_
#define TOPOS_CLIENT_FRAME_SOURCE_H_

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "opencv2/core.hpp"

namespace topos::client {

// One frame: its encoded file (JPEG/PNG) or its pixels (BGR or grey), or
// both.
struct SourceFrame {
  std::string encoded;  // file bytes; empty for video and camera frames
  cv::Mat pixels;       // empty for folder frames until decoded
  std::string label;    // file name or "frame N", for logs
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next frame; OUT_OF_RANGE at the end of the source, another error if
  // a frame cannot be read (the caller may skip it and go on).
  virtual absl::StatusOr<SourceFrame> Next() = 0;
  // Frames in the source, or -1 when unknown (cameras, streams).
  virtual int64_t size() const = 0;
};

// The JPEG/PNG files of `dir` in name order. NOT_FOUND if `dir` is not a
// folder or has no such file.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenImageFolder(const std::string& dir);
// The files OpenImageFolder streams, in its order (frame i is element i - 1).
absl::StatusOr<std::vector<std::filesystem::path>> ListImageFolder(const std::string& dir);

// A video file or network stream (a path or URL cv::VideoCapture opens).
// NOT_FOUND when it cannot be opened.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenVideo(const std::string& path_or_url);

// A V4L2 camera: `/dev/videoN` or a bare device number, optionally asking
// for `width` x `height` (0 = the camera's default). NOT_FOUND when it
// cannot be opened.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenCamera(const std::string& device, int width,
                                                        int height);

}  // namespace topos::client

#endif  // TOPOS_CLIENT_FRAME_SOURCE_H_
