#include "bench/lib/pr_plot.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace topos::bench {
namespace {

const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrid(225, 225, 225);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

void PutCentred(cv::Mat* image, const std::string& text, cv::Point centre, double scale) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, kFont, scale, 1, &baseline);
  cv::putText(*image, text, {centre.x - size.width / 2, centre.y + size.height / 2}, kFont, scale,
              kBlack, 1, cv::LINE_AA);
}

}  // namespace

absl::Status PrPlotOptions::Validate() const {
  if (width < 300) return absl::InvalidArgumentError("PrPlotOptions.width must be >= 300");
  if (height < 250) return absl::InvalidArgumentError("PrPlotOptions.height must be >= 250");
  if (left < 0 || right < 0 || top < 0 || bottom < 0) {
    return absl::InvalidArgumentError("PrPlotOptions margins must be >= 0");
  }
  if (left + right >= width - 50 || top + bottom >= height - 50) {
    return absl::InvalidArgumentError("PrPlotOptions margins leave no plot area");
  }
  return absl::OkStatus();
}

cv::Point PlotPixel(const PrPlotOptions& o, double recall, double precision) {
  const double r = std::clamp(recall, 0.0, 1.0), p = std::clamp(precision, 0.0, 1.0);
  const int plot_w = o.width - o.left - o.right, plot_h = o.height - o.top - o.bottom;
  return {o.left + static_cast<int>(std::lround(r * plot_w)),
          o.top + static_cast<int>(std::lround((1.0 - p) * plot_h))};
}

cv::Scalar CurveColour(int index) {
  // Tableau-10 followed by ten darker / more saturated tones (BGR).
  static const cv::Scalar kPalette[] = {
      {180, 119, 31}, {14, 127, 255},  {44, 160, 44},   {40, 39, 214},  {189, 103, 148},
      {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23},
      {128, 0, 0},    {0, 0, 128},     {0, 100, 0},     {128, 0, 128},  {0, 128, 128},
      {0, 69, 255},   {255, 0, 255},   {50, 50, 50},    {0, 215, 255},  {255, 144, 30}};
  constexpr int kColours = sizeof(kPalette) / sizeof(kPalette[0]);
  return kPalette[index % kColours];
}

absl::StatusOr<cv::Mat> DrawPrecisionRecallPlot(const std::vector<PrCurve>& curves,
                                                const std::string& title, const PrPlotOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  for (const PrCurve& c : curves) {
    for (const PrecisionRecallPoint& p : c.points) {
      if (!std::isfinite(p.precision) || !std::isfinite(p.recall)) {
        return absl::InvalidArgumentError(
            absl::StrCat("curve '", c.label, "': a point has a non-finite precision or recall"));
      }
    }
  }
  // The legend sits right of the plot area, in extra width, so it hides no
  // curve.
  int legend_width = 0;
  for (const PrCurve& c : curves) {
    int baseline = 0;
    legend_width =
        std::max(legend_width, cv::getTextSize(c.label, kFont, 0.45, 1, &baseline).width);
  }
  const int legend_box = curves.empty() ? 0 : legend_width + 50;
  cv::Mat image(o.height, o.width + legend_box, CV_8UC3, cv::Scalar(255, 255, 255));
  // Grid and tick labels every 0.2.
  for (int i = 0; i <= 5; ++i) {
    const double v = 0.2 * i;
    const std::string label = absl::StrFormat("%.1f", v);
    cv::line(image, PlotPixel(o, v, 0), PlotPixel(o, v, 1), kGrid, 1);
    cv::line(image, PlotPixel(o, 0, v), PlotPixel(o, 1, v), kGrid, 1);
    PutCentred(&image, label, PlotPixel(o, v, 0) + cv::Point(0, 16), 0.45);
    PutCentred(&image, label, PlotPixel(o, 0, v) - cv::Point(22, 0), 0.45);
  }
  cv::rectangle(image, PlotPixel(o, 0, 1), PlotPixel(o, 1, 0), kBlack, 1);
  PutCentred(&image, "recall", {o.left + (o.width - o.left - o.right) / 2, o.height - 18}, 0.55);
  // The y label, written horizontally above the axis (putText cannot rotate).
  cv::putText(image, "precision", {4, o.top - 12}, kFont, 0.5, kBlack, 1, cv::LINE_AA);
  PutCentred(&image, title, {o.width / 2, 18}, 0.6);

  for (size_t c = 0; c < curves.size(); ++c) {
    const std::vector<PrecisionRecallPoint>& points = curves[c].points;
    if (points.empty()) continue;
    std::vector<cv::Point> line = {PlotPixel(o, 0.0, points.front().precision)};
    for (const PrecisionRecallPoint& p : points)
      line.push_back(PlotPixel(o, p.recall, p.precision));
    cv::polylines(image, line, /*isClosed=*/false, CurveColour(static_cast<int>(c)), 2,
                  cv::LINE_AA);
  }
  if (!curves.empty()) {
    const int row = 18, x0 = o.width - o.right + 10, x1 = x0 + legend_width + 40;
    const int y0 = o.top + 8, y1 = y0 + row * static_cast<int>(curves.size()) + 6;
    cv::rectangle(image, {x0, y0}, {x1, y1}, cv::Scalar(255, 255, 255), cv::FILLED);
    cv::rectangle(image, {x0, y0}, {x1, y1}, kBlack, 1);
    for (size_t c = 0; c < curves.size(); ++c) {
      const int y = y0 + 6 + row * static_cast<int>(c) + row / 2;
      cv::line(image, {x0 + 6, y}, {x0 + 30, y}, CurveColour(static_cast<int>(c)), 2);
      cv::putText(image, curves[c].label, {x0 + 36, y + 5}, kFont, 0.45, kBlack, 1, cv::LINE_AA);
    }
  }
  return image;
}

absl::Status WritePrecisionRecallPlot(const std::vector<PrCurve>& curves, const std::string& title,
                                      const std::string& path, const PrPlotOptions& options) {
  absl::StatusOr<cv::Mat> image = DrawPrecisionRecallPlot(curves, title, options);
  if (!image.ok()) return image.status();
  bool written = false;
  try {
    written = cv::imwrite(path, *image);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("cannot encode ", path, ": ", e.what()));
  }
  if (!written) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

}  // namespace topos::bench
