#include "rhp/sim/renderer.h"

#include <array>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>

namespace rhp::sim {
namespace {

cv::Scalar to_scalar(const cv::Vec3b& c) {
  return {double(c[0]), double(c[1]), double(c[2])};
}

}  // namespace

Renderer::Renderer(const RenderConfig& config) : config_(config) {
  if (config_.abstract_size_px < 8 || config_.pretty_size_px < 64 || config_.view_size_m <= 0.0)
    throw std::invalid_argument("RenderConfig: sizes out of range");
}

cv::Point2d Renderer::to_pixel(double x, double y, int size_px) const {
  const double scale = size_px / config_.view_size_m;
  return {(x + config_.view_size_m / 2.0) * scale, (config_.view_size_m / 2.0 - y) * scale};
}

void Renderer::draw(const SceneState& state, cv::Mat& image, bool pretty) const {
  const int size = image.rows;
  const int line = pretty ? cv::LINE_AA : cv::LINE_8;
  // Sub-pixel precision for fillConvexPoly/circle: coordinates are scaled by 2^shift.
  constexpr int kShift = 4;
  constexpr double kScale = 1 << kShift;
  const double px_per_m = size / config_.view_size_m;
  auto fixed = [&](double x, double y) {
    const cv::Point2d p = to_pixel(x, y, size);
    return cv::Point(static_cast<int>(std::lround(p.x * kScale)),
                     static_cast<int>(std::lround(p.y * kScale)));
  };
  auto rotated_rect = [&](double cx, double cy, double yaw, double sx, double sy,
                          const cv::Scalar& colour) {
    const double c = std::cos(yaw);
    const double s = std::sin(yaw);
    std::array<cv::Point, 4> corners;
    const double hx = sx / 2.0;
    const double hy = sy / 2.0;
    const std::array<std::array<double, 2>, 4> local = {
        {{hx, hy}, {-hx, hy}, {-hx, -hy}, {hx, -hy}}};
    for (std::size_t i = 0; i < 4; ++i)
      corners[i] =
          fixed(cx + c * local[i][0] - s * local[i][1], cy + s * local[i][0] + c * local[i][1]);
    cv::fillConvexPoly(image, corners.data(), 4, colour, line, kShift);
    if (pretty) {
      const cv::Point* poly = corners.data();
      const int n = 4;
      cv::polylines(image, &poly, &n, 1, true, cv::Scalar(30, 30, 30), 1, line, kShift);
    }
  };
  auto disc = [&](double cx, double cy, double r, const cv::Scalar& colour) {
    cv::circle(image, fixed(cx, cy), static_cast<int>(std::lround(r * px_per_m * kScale)), colour,
               cv::FILLED, line, kShift);
  };

  image.setTo(to_scalar(AbstractPalette::outside()));
  if (pretty) image.setTo(cv::Scalar(40, 30, 25));
  rotated_rect(0.0, 0.0, 0.0, state.table_size_x, state.table_size_y,
               pretty ? cv::Scalar(170, 180, 185) : to_scalar(AbstractPalette::table()));
  disc(state.region_x, state.region_y, state.region_radius,
       pretty ? cv::Scalar(90, 200, 90) : to_scalar(AbstractPalette::region()));
  for (const SceneObject& o : state.objects) {
    const cv::Scalar colour =
        o.is_target ? (pretty ? cv::Scalar(40, 40, 220) : to_scalar(AbstractPalette::target()))
                    : (pretty ? cv::Scalar(200, 120, 40) : to_scalar(AbstractPalette::clutter()));
    if (o.shape == ShapeKind::kBox) {
      rotated_rect(o.x, o.y, o.yaw, o.size_x, o.size_y, colour);
    } else {
      disc(o.x, o.y, o.size_x / 2.0, colour);
    }
  }
  const GripperState& g = state.gripper;
  const double offset = g.jaw_gap / 2.0 + state.finger_width / 2.0;
  const double c = std::cos(g.yaw);
  const double s = std::sin(g.yaw);
  const cv::Scalar gripper_colour =
      pretty ? cv::Scalar(20, 220, 240) : to_scalar(AbstractPalette::gripper());
  for (double side : {1.0, -1.0}) {
    rotated_rect(g.x - s * side * offset, g.y + c * side * offset, g.yaw, state.finger_length,
                 state.finger_width, gripper_colour);
  }
  if (pretty) {
    // Palm bar joining the fingers behind them, drawn as an outline (it is above the objects).
    const double back = -state.finger_length / 2.0;
    const cv::Point a = fixed(g.x + c * back - s * offset, g.y + s * back + c * offset);
    const cv::Point b = fixed(g.x + c * back + s * offset, g.y + s * back - c * offset);
    cv::line(image, a, b, gripper_colour, 2, line, kShift);
  }
}

void Renderer::render_abstract(const SceneState& state, cv::Mat& out) const {
  out.create(config_.abstract_size_px, config_.abstract_size_px, CV_8UC3);
  draw(state, out, false);
}

cv::Mat Renderer::render_abstract(const SceneState& state) const {
  cv::Mat out;
  render_abstract(state, out);
  return out;
}

cv::Mat Renderer::render_pretty(const SceneState& state, const std::string& caption) const {
  cv::Mat out(config_.pretty_size_px, config_.pretty_size_px, CV_8UC3);
  draw(state, out, true);
  if (!caption.empty()) {
    cv::putText(out, caption, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
  }
  return out;
}

bool write_contact_sheet(const std::string& path, const std::vector<cv::Mat>& frames, int columns,
                         int tile_px) {
  if (frames.empty() || columns < 1 || tile_px < 8) return false;
  const int cols = std::min(columns, static_cast<int>(frames.size()));
  const int rows = (static_cast<int>(frames.size()) + cols - 1) / cols;
  cv::Mat sheet(rows * tile_px, cols * tile_px, CV_8UC3, cv::Scalar(0, 0, 0));
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const int r = static_cast<int>(i) / cols;
    const int c = static_cast<int>(i) % cols;
    cv::Mat tile = sheet(cv::Rect(c * tile_px, r * tile_px, tile_px, tile_px));
    cv::resize(frames[i], tile, tile.size(), 0, 0, cv::INTER_AREA);
  }
  return cv::imwrite(path, sheet);
}

struct VideoRecorder::Impl {
  cv::VideoWriter writer;
  int size_px = 0;
  int frames = 0;
};

VideoRecorder::VideoRecorder(const std::string& path, int size_px, double fps)
    : impl_(std::make_shared<Impl>()) {
  impl_->size_px = size_px;
  impl_->writer.open(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                     cv::Size(size_px, size_px), true);
  if (!impl_->writer.isOpened())
    throw std::runtime_error("cannot open video file '" + path + "' for writing");
}

void VideoRecorder::add(const cv::Mat& frame, int repeat) {
  if (frame.rows != impl_->size_px || frame.cols != impl_->size_px || frame.type() != CV_8UC3)
    throw std::invalid_argument("VideoRecorder::add: frame size or type differs from the video's");
  for (int i = 0; i < repeat; ++i) {
    impl_->writer.write(frame);
    ++impl_->frames;
  }
}

void VideoRecorder::close() {
  impl_->writer.release();
}
int VideoRecorder::frames() const {
  return impl_->frames;
}

}  // namespace rhp::sim
