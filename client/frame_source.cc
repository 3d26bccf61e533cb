#include "client/frame_source.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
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

  absl::StatusOr<SourceFrame> Next() override {
    if (next_ >= files_.size()) return absl::OutOfRangeError("end of image folder");
    const std::filesystem::path& path = files_[next_++];
    SourceFrame frame;
    frame.label = path.filename().string();
    std::ifstream in(path, std::ios::binary);
    std::stringstream buffer;
    buffer << in.rdbuf();
    if (!in) return absl::UnavailableError(absl::StrCat("cannot read ", frame.label));
    frame.encoded = buffer.str();
    return frame;
  }

  int64_t size() const override { return static_cast<int64_t>(files_.size()); }

 private:
  std::vector<std::filesystem::path> files_;
  size_t next_ = 0;
};

// Video files, network streams and cameras: pixels from cv::VideoCapture.
class CaptureSource final : public FrameSource {
 public:
  CaptureSource(std::unique_ptr<cv::VideoCapture> capture, int64_t size)
      : capture_(std::move(capture)), size_(size) {}

  absl::StatusOr<SourceFrame> Next() override {
    SourceFrame frame;
    try {
      if (!capture_->read(frame.pixels) || frame.pixels.empty()) {
        return absl::OutOfRangeError("end of video");
      }
    } catch (const cv::Exception& e) {
      return absl::InternalError(absl::StrCat("video: ", e.what()));
    }
    frame.label = absl::StrCat("frame ", ++count_);
    return frame;
  }

  int64_t size() const override { return size_; }

 private:
  std::unique_ptr<cv::VideoCapture> capture_;
  const int64_t size_;
  int64_t count_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<FrameSource>> OpenImageFolder(const std::string& dir) {
  absl::StatusOr<std::vector<std::filesystem::path>> files = ListImageFolder(dir);
  if (!files.ok()) return files.status();
  return std::make_unique<ImageFolderSource>(*std::move(files));
}

absl::StatusOr<std::vector<std::filesystem::path>> ListImageFolder(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return absl::NotFoundError(absl::StrCat("image folder not found: ", dir));
  }
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && IsImageFile(entry.path())) files.push_back(entry.path());
  }
  if (ec) return absl::NotFoundError(absl::StrCat("cannot list ", dir, ": ", ec.message()));
  if (files.empty()) return absl::NotFoundError(absl::StrCat("no JPEG/PNG files in ", dir));
  std::sort(files.begin(), files.end());
  return files;
}

absl::StatusOr<std::unique_ptr<FrameSource>> OpenVideo(const std::string& path_or_url) {
  // A missing file is said so at once. Handing it to CAP_ANY would probe every
  // backend, gphoto2's USB camera autodetection included, for a file that is
  // not there. URLs and image-sequence patterns (img_%04d.jpg) go to OpenCV.
  const bool url = path_or_url.find("://") != std::string::npos;
  const bool pattern = path_or_url.find('%') != std::string::npos;
  std::error_code error;
  if (!url && !pattern && !std::filesystem::exists(path_or_url, error)) {
    return absl::NotFoundError(absl::StrCat("cannot open video ", path_or_url, ": no such file"));
  }
  auto capture = std::make_unique<cv::VideoCapture>();
  try {
    if (!capture->open(path_or_url, cv::CAP_ANY)) {
      return absl::NotFoundError(absl::StrCat("cannot open video ", path_or_url));
    }
  } catch (const cv::Exception& e) {
    return absl::NotFoundError(absl::StrCat("cannot open video ", path_or_url, ": ", e.what()));
  }
  // Files know their length; live streams report 0 or less.
  const double count = capture->get(cv::CAP_PROP_FRAME_COUNT);
  return std::make_unique<CaptureSource>(std::move(capture),
                                         count >= 1 ? static_cast<int64_t>(count) : -1);
}

absl::StatusOr<std::unique_ptr<FrameSource>> OpenCamera(const std::string& device, int width,
                                                        int height) {
  std::string_view spec = device;
  if (spec.rfind("/dev/video", 0) == 0) spec.remove_prefix(10);
  int index = -1;
  if (!absl::SimpleAtoi(absl::string_view(spec.data(), spec.size()), &index) || index < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("camera ", device, ": expected /dev/videoN or a device number"));
  }
  auto capture = std::make_unique<cv::VideoCapture>();
  try {
    if (!capture->open(index, cv::CAP_V4L2)) {
      return absl::NotFoundError(absl::StrCat("cannot open camera ", device));
    }
    if (width > 0) capture->set(cv::CAP_PROP_FRAME_WIDTH, width);
    if (height > 0) capture->set(cv::CAP_PROP_FRAME_HEIGHT, height);
  } catch (const cv::Exception& e) {
    return absl::NotFoundError(absl::StrCat("cannot open camera ", device, ": ", e.what()));
  }
  return std::make_unique<CaptureSource>(std::move(capture), -1);
}

}  // namespace topos::client
