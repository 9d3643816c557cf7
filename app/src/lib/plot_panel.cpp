#include "rhp/app/plot_panel.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace rhp::app {

void draw_panel(cv::Mat& img, const cv::Rect& area, const std::string& title,
                const std::string& y_label, const std::vector<std::string>& x_labels,
                const std::vector<PlotSeries>& series, double y_lo, double y_hi,
                const std::string& reference_name, double reference, bool legend_low,
                const std::string& x_title) {
  const cv::Scalar black(0, 0, 0);
  const cv::Scalar grey(200, 200, 200);
  const int left = area.x + 60;
  const int right = area.x + area.width - 15;
  const int top = area.y + 40;
  const int bottom = area.y + area.height - 50;
  cv::putText(img, title, {area.x + 10, area.y + 22}, cv::FONT_HERSHEY_SIMPLEX, 0.55, black, 1,
              cv::LINE_AA);
  auto ypix = [&](double v) {
    const double f = (v - y_lo) / std::max(y_hi - y_lo, 1e-12);
    return static_cast<int>(std::lround(bottom - std::clamp(f, 0.0, 1.0) * (bottom - top)));
  };
  const int n = static_cast<int>(x_labels.size());
  auto xpix = [&](int i) {
    return n <= 1 ? (left + right) / 2 : left + 15 + i * (right - left - 30) / (n - 1);
  };
  for (int k = 0; k <= 4; ++k) {
    const double v = y_lo + (y_hi - y_lo) * k / 4.0;
    const int y = ypix(v);
    cv::line(img, {left, y}, {right, y}, grey, 1);
    std::ostringstream t;
    t << std::setprecision(3) << v;
    cv::putText(img, t.str(), {area.x + 5, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.38, black, 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, {left, top}, {right, bottom}, black, 1);
  for (int i = 0; i < n; ++i) {
    cv::putText(img, x_labels[static_cast<std::size_t>(i)], {xpix(i) - 18, bottom + 18},
                cv::FONT_HERSHEY_SIMPLEX, 0.38, black, 1, cv::LINE_AA);
  }
  cv::putText(img, x_title, {left + 40, bottom + 40}, cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1,
              cv::LINE_AA);
  cv::putText(img, y_label, {left + 5, top - 6}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1,
              cv::LINE_AA);
  const int entries = static_cast<int>(series.size()) + (reference_name.empty() ? 0 : 1);
  int legend_y = legend_low ? bottom - 10 - 16 * (entries - 1) : top + 16;
  if (!reference_name.empty()) {
    const int y = ypix(reference);
    for (int x = left; x < right; x += 12)
      cv::line(img, {x, y}, {std::min(x + 6, right), y}, black, 1);
    cv::putText(img, reference_name, {right - 150, legend_y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black,
                1, cv::LINE_AA);
    legend_y += 16;
  }
  for (const PlotSeries& s : series) {
    for (int i = 0; i < n; ++i) {
      const double v = s.values[static_cast<std::size_t>(i)];
      const cv::Point p(xpix(i), ypix(v));
      if (!s.errors.empty()) {
        const double e = s.errors[static_cast<std::size_t>(i)];
        cv::line(img, {p.x, ypix(v - e)}, {p.x, ypix(v + e)}, s.colour, 1);
      }
      cv::circle(img, p, 4, s.colour, cv::FILLED, cv::LINE_AA);
      if (i > 0)
        cv::line(img, {xpix(i - 1), ypix(s.values[static_cast<std::size_t>(i - 1)])}, p, s.colour,
                 2, cv::LINE_AA);
    }
    cv::putText(img, s.name, {right - 150, legend_y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, s.colour, 1,
                cv::LINE_AA);
    legend_y += 16;
  }
}

}  // namespace rhp::app
