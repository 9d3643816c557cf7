#pragma once
// One panel of a line plot drawn with OpenCV, for the PNG pictures the sweeps and the tuning
// write: categorical x (the candidates), linear y, one line per series with optional +- bars,
// an optional dashed reference line and a legend.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace rhp::app {

struct PlotSeries {
  std::string name;
  cv::Scalar colour;
  std::vector<double> values;
  std::vector<double> errors;  ///< optional +- bars
};

/// Draws into `area` of `img`: y in [y_lo, y_hi] (values outside are clamped to the frame), a
/// dashed line at `reference` named `reference_name` unless that is empty, the legend at the top
/// right (bottom right with `legend_low`), `x_title` under the axis.
void draw_panel(cv::Mat& img, const cv::Rect& area, const std::string& title,
                const std::string& y_label, const std::vector<std::string>& x_labels,
                const std::vector<PlotSeries>& series, double y_lo, double y_hi,
                const std::string& reference_name, double reference, bool legend_low = false,
                const std::string& x_title = "time budget per decision");

}  // namespace rhp::app
