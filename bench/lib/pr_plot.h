// Precision-recall plots drawn with OpenCV (no plotting library): one image
// with axes (recall 0..1 across, precision 0..1 up), tick labels every 0.2,
// a light grid, a title, one coloured polyline per curve and a legend to the
// right of the plot area (the image is widened by the legend's width).
//
// A curve is drawn from recall 0 at its first point's precision (the same
// start the AUC-PR of retrieval_metrics.h takes) through every point in
// order.
//
// Plain functions; thread-safe.
#ifndef TOPOS_BENCH_LIB_PR_PLOT_H_
#define TOPOS_BENCH_LIB_PR_PLOT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "bench/lib/retrieval_metrics.h"
#include "opencv2/core.hpp"

namespace topos::bench {

struct PrCurve {
  std::string label;  // legend text
  std::vector<PrecisionRecallPoint> points;
};

struct PrPlotOptions {
  int width = 900;   // >= 300
  int height = 650;  // >= 250
  // Plot-area margins, pixels.
  int left = 70, right = 30, top = 50, bottom = 60;

  absl::Status Validate() const;
};

// The plot area's pixel for (recall, precision), both clamped to [0, 1].
cv::Point PlotPixel(const PrPlotOptions& options, double recall, double precision);

// The colour (BGR) of curve `index`; a fixed palette, repeated after 20.
cv::Scalar CurveColour(int index);

// Draws `curves` (may be empty: axes only) as CV_8UC3 on white, options.height
// rows and options.width columns plus the legend's width.
// INVALID_ARGUMENT for bad options or a point with a non-finite precision
// or recall.
absl::StatusOr<cv::Mat> DrawPrecisionRecallPlot(const std::vector<PrCurve>& curves,
                                                const std::string& title,
                                                const PrPlotOptions& options = {});

// Draws and writes a PNG to `path`. INTERNAL if the file cannot be written.
absl::Status WritePrecisionRecallPlot(const std::vector<PrCurve>& curves, const std::string& title,
                                      const std::string& path, const PrPlotOptions& options = {});

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_PR_PLOT_H_
