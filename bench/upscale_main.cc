// topos-upscale: a traversal as a higher-resolution camera would have seen
// it, for checking the server's reduced-scale JPEG decode
// (server/image_decoder.h) on real frames wider than twice the working width.
//
//   topos-upscale --in DIR --jpeg-out DIR --png-out DIR --width W --height H
//
// Every .jpg/.jpeg/.png of --in, enlarged (bicubic) to W x H, is written to
// --jpeg-out as a quality-90 JPEG (grey stays grey), and that JPEG's full
// OpenCV decode (IMREAD_ANYCOLOR, the server's full-size path) to --png-out
// as a PNG. The server decodes the PNGs in full and may decode the JPEGs at
// reduced scale, so `topos-eval --server` over the two folders compares the
// two decode paths on the same pixels. Exit status 0, or 2 on any error.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{"Upscaled copies of a traversal: JPEG and the PNG of its full decode"};
  std::string in, jpeg_out, png_out;
  int width = 0, height = 0;
  app.add_option("--in", in, "traversal folder")->required();
  app.add_option("--jpeg-out", jpeg_out, "folder for the upscaled JPEGs")->required();
  app.add_option("--png-out", png_out, "folder for the PNGs of their full decode")->required();
  app.add_option("--width", width, "width in pixels")->required()->check(CLI::Range(1, 16384));
  app.add_option("--height", height, "height in pixels")->required()->check(CLI::Range(1, 16384));
  CLI11_PARSE(app, argc, argv);
  std::error_code ec;
  std::vector<fs::path> frames;
  for (const auto& entry : fs::directory_iterator(in, ec)) {
    const std::string ext = entry.path().extension().string();
    if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") frames.push_back(entry.path());
  }
  if (ec || frames.empty()) {
    std::fprintf(stderr, "topos-upscale: no frames in %s\n", in.c_str());
    return 2;
  }
  fs::create_directories(jpeg_out, ec);
  fs::create_directories(png_out, ec);
  for (const fs::path& path : frames) {
    const cv::Mat frame = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
    if (frame.empty()) {
      std::fprintf(stderr, "topos-upscale: cannot decode %s\n", path.c_str());
      return 2;
    }
    cv::Mat large;
    cv::resize(frame, large, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
    const std::string stem = path.stem().string();
    const std::string jpeg = (fs::path(jpeg_out) / (stem + ".jpg")).string();
    const cv::Mat full = cv::imwrite(jpeg, large, {cv::IMWRITE_JPEG_QUALITY, 90})
                             ? cv::imread(jpeg, cv::IMREAD_ANYCOLOR)
                             : cv::Mat();
    if (full.empty() || !cv::imwrite((fs::path(png_out) / (stem + ".png")).string(), full,
                                     {cv::IMWRITE_PNG_COMPRESSION, 1})) {
      std::fprintf(stderr, "topos-upscale: cannot write %s\n", stem.c_str());
      return 2;
    }
  }
  std::printf("%zu frames at %d x %d\n", frames.size(), width, height);
  return 0;
}
