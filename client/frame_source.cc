#include "client/frame_source.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/image_header.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/videoio.hpp"

namespace topos::client {
namespace {

bool IsImageFile(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png";
}

class ImageFolderSource final : public FrameSource {
 public:
  explicit ImageFolderSource(std::vector<std::filesystem::path> files) : files_(std::move(files)) {}

  absl::StatusOr<EncodedFrame> Next() override {
    if (next_ >= files_.size()) return absl::OutOfRangeError("end of image folder");
    const std::filesystem::path& path = files_[next_++];
    std::ifstream in(path, std::ios::binary);
    if (!in) return absl::UnavailableError(absl::StrCat("cannot read ", path.filename().string()));
    std::stringstream buffer;
    buffer << in.rdbuf();
    EncodedFrame frame;
    frame.data = buffer.str();
    frame.label = path.filename().string();
    // The server checks the claimed size against the file's header; read it
    // from the header too, without decoding the frame.
    absl::StatusOr<ImageHeader> header = ReadImageHeader(frame.data);
    if (!header.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(frame.label, ": ", header.status().message()));
    }
    frame.width = static_cast<int>(header->width);
    frame.height = static_cast<int>(header->height);
    return frame;
  }

 private:
  std::vector<std::filesystem::path> files_;
  size_t next_ = 0;
};

class VideoSource final : public FrameSource {
 public:
  VideoSource(std::unique_ptr<cv::VideoCapture> capture, int jpeg_quality)
      : capture_(std::move(capture)), jpeg_quality_(jpeg_quality) {}

  absl::StatusOr<EncodedFrame> Next() override {
    cv::Mat image;
    try {
      if (!capture_->read(image) || image.empty()) return absl::OutOfRangeError("end of video");
      std::vector<uchar> bytes;
      if (!cv::imencode(".jpg", image, bytes, {cv::IMWRITE_JPEG_QUALITY, jpeg_quality_})) {
        return absl::InternalError("JPEG encoding failed");
      }
      EncodedFrame frame;
      frame.data.assign(bytes.begin(), bytes.end());
      frame.width = image.cols;
      frame.height = image.rows;
      frame.label = absl::StrCat("frame ", ++count_);
      return frame;
    } catch (const cv::Exception& e) {
      return absl::InternalError(absl::StrCat("video: ", e.what()));
    }
  }

 private:
  std::unique_ptr<cv::VideoCapture> capture_;
  int jpeg_quality_;
  int64_t count_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<FrameSource>> OpenImageFolder(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return absl::NotFoundError(absl::StrCat("image folder not found: ", dir));
  }
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && IsImageFile(entry.path())) files.push_back(entry.path());
  }
  if (files.empty()) return absl::NotFoundError(absl::StrCat("no JPEG/PNG files in ", dir));
  std::sort(files.begin(), files.end());
  return std::make_unique<ImageFolderSource>(std::move(files));
}

absl::StatusOr<std::unique_ptr<FrameSource>> OpenVideo(const std::string& path_or_device,
                                                       int jpeg_quality) {
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    return absl::InvalidArgumentError("jpeg_quality must be in [1, 100]");
  }
  auto capture = std::make_unique<cv::VideoCapture>();
  int device = -1;
  std::string_view spec = path_or_device;
  if (spec.rfind("/dev/video", 0) == 0) spec.remove_prefix(10);
  try {
    bool opened = absl::SimpleAtoi(absl::string_view(spec.data(), spec.size()), &device)
                      ? capture->open(device, cv::CAP_ANY)
                      : capture->open(path_or_device, cv::CAP_ANY);
    if (!opened) return absl::NotFoundError(absl::StrCat("cannot open video ", path_or_device));
  } catch (const cv::Exception& e) {
    return absl::NotFoundError(absl::StrCat("cannot open video ", path_or_device, ": ", e.what()));
  }
  return std::make_unique<VideoSource>(std::move(capture), jpeg_quality);
}

}  // namespace topos::client
