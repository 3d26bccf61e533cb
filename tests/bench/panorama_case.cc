#include "tests/bench/panorama_case.h"

#include <string>
#include <tuple>

#include "opencv2/imgproc.hpp"

namespace topos::bench {
namespace {

cv::Mat Panorama(int seed) {
  cv::Mat image(240, 320 + 20 * 4, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 6.0);
  // Stretch the blurred noise back to a usable contrast.
  cv::normalize(image, image, 30, 230, cv::NORM_MINMAX);
  return image;
}

void AppendPlace(Traversal* t, const cv::Mat& pano, const std::string& label, bool labels) {
  for (int j = 0; j < 20; ++j) {
    t->frames.push_back(pano(cv::Rect(4 * j, 0, 320, 240)).clone());
    if (labels) t->place_labels.push_back(label);
  }
}

void AppendBlack(Traversal* t, bool labels) {
  for (int j = 0; j < 5; ++j) {
    t->frames.push_back(cv::Mat::zeros(240, 320, CV_8UC3));
    if (labels) t->place_labels.push_back("");
  }
}

}  // namespace

PanoramaCase MakePanoramaCase(bool place_labels) {
  const cv::Mat a = Panorama(11), b = Panorama(22), c = Panorama(33);
  PanoramaCase k;
  k.learn.resize(1);
  k.revisit.resize(1);
  k.learn[0].name = "learn";
  k.revisit[0].name = "revisit";
  for (const auto& [traversal, second, second_label, third, third_label] :
       {std::tuple{&k.learn[0], b, "B", c, "C"}, std::tuple{&k.revisit[0], c, "C", b, "B"}}) {
    AppendPlace(traversal, a, "A", place_labels);
    AppendBlack(traversal, place_labels);
    AppendPlace(traversal, second, second_label, place_labels);
    AppendBlack(traversal, place_labels);
    AppendPlace(traversal, third, third_label, place_labels);
  }
  return k;
}

}  // namespace topos::bench
