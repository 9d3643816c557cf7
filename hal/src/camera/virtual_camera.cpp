#include "rhp/hal/camera/virtual_camera.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "rhp/hal/camera/marker_geometry.h"

namespace rhp::hal::camera {
namespace {

constexpr double kPi = 3.14159265358979323846;
/// Fixed-point bits of the polygon vertices handed to OpenCV's rasteriser (1/16 pixel).
constexpr int kShiftBits = 4;
constexpr int kCylinderSegments = 48;

const cv::Scalar kFloorColour(45, 45, 50);
const cv::Scalar kTableColour(150, 165, 180);
const cv::Scalar kTopFaceColour(235, 235, 235);
const cv::Scalar kBlack(20, 20, 20);
const cv::Scalar kWhite(240, 240, 240);

/// Side colours: the target reddish, clutter in a few muted tones picked by id.
cv::Scalar side_colour(const scene::SceneObject& object) {
  if (object.is_target) return {60, 60, 170};
  static const cv::Scalar kClutter[] = {
      {150, 90, 50}, {60, 130, 60}, {120, 60, 120}, {40, 120, 150}};
  return kClutter[static_cast<std::size_t>(std::max(object.id, 0)) % 4];
}

class Rasteriser {
 public:
  Rasteriser(cv::Mat& canvas, const PinholeCamera& camera) : canvas_(canvas), camera_(camera) {}

  /// Fills the convex polygon whose table-frame vertices are `points` (or, with `hull`, the
  /// convex hull of them). Points behind the camera skip the polygon.
  void fill(const std::vector<Eigen::Vector3d>& points, const cv::Scalar& colour, bool hull) {
    std::vector<cv::Point> pixels;
    pixels.reserve(points.size());
    const double scale = static_cast<double>(VirtualCameraRenderer::kSupersample);
    const double offset = (scale - 1.0) / 2.0;
    for (const Eigen::Vector3d& p : points) {
      const auto pixel = camera_.project(p);
      if (!pixel) return;
      // Final pixel u covers supersampled pixels S*u .. S*u + S - 1, centred at S*u + (S-1)/2.
      const double us = (pixel->x() * scale + offset) * (1 << kShiftBits);
      const double vs = (pixel->y() * scale + offset) * (1 << kShiftBits);
      pixels.emplace_back(static_cast<int>(std::lround(us)), static_cast<int>(std::lround(vs)));
    }
    if (hull) {
      std::vector<cv::Point> hull_pixels;
      cv::convexHull(pixels, hull_pixels);
      pixels.swap(hull_pixels);
    }
    cv::fillConvexPoly(canvas_, pixels, colour, cv::LINE_8, kShiftBits);
  }

 private:
  cv::Mat& canvas_;
  const PinholeCamera& camera_;
};

/// Footprint outline of an object in its own frame (box corners, or a polygon for a cylinder).
std::vector<Eigen::Vector2d> outline(const scene::SceneObject& object) {
  std::vector<Eigen::Vector2d> local;
  if (object.shape == scene::ShapeKind::kBox) {
    const double hx = object.size_x / 2.0;
    const double hy = object.size_y / 2.0;
    local = {{-hx, -hy}, {hx, -hy}, {hx, hy}, {-hx, hy}};
  } else {
    const double radius = std::min(object.size_x, object.size_y) / 2.0;
    for (int k = 0; k < kCylinderSegments; ++k) {
      const double angle = 2.0 * kPi * k / kCylinderSegments;
      local.emplace_back(radius * std::cos(angle), radius * std::sin(angle));
    }
  }
  return local;
}

Eigen::Vector3d to_table(const scene::SceneObject& object, const Eigen::Vector2d& local, double z) {
  const double c = std::cos(object.yaw);
  const double s = std::sin(object.yaw);
  return {object.x + c * local.x() - s * local.y(), object.y + s * local.x() + c * local.y(), z};
}

}  // namespace

VirtualCameraRenderer::VirtualCameraRenderer(const CameraConfig& config)
    : config_(config),
      camera_(PinholeCamera::from_mount(config.intrinsics, config.mount)),
      dictionary_id_(aruco_dictionary_id(config.table_markers.dictionary)) {
  const auto dictionary = cv::aruco::getPredefinedDictionary(dictionary_id_);
  const int cells = dictionary->markerSize + 2;
  for (int id = 0; id <= aruco_max_id(config.table_markers.dictionary); ++id) {
    cv::Mat bits;
    cv::aruco::drawMarker(dictionary, id, cells, bits, 1);
    marker_bits_[id] = bits;
  }
  const Intrinsics& in = config.intrinsics;
  lighting_.create(in.height_px, in.width_px, CV_32F);
  const double du = std::cos(config.effects.light_direction_rad);
  const double dv = std::sin(config.effects.light_direction_rad);
  // Normalise the gradient over the image: t = 0 at the darkest corner, 1 at the brightest.
  double t_min = 1e300;
  double t_max = -1e300;
  for (const double u : {0.0, in.width_px - 1.0}) {
    for (const double v : {0.0, in.height_px - 1.0}) {
      t_min = std::min(t_min, u * du + v * dv);
      t_max = std::max(t_max, u * du + v * dv);
    }
  }
  const double span = std::max(t_max - t_min, 1e-9);
  const double lo = config.effects.light_min;
  const double hi = config.effects.light_max;
  for (int v = 0; v < in.height_px; ++v) {
    auto* row = lighting_.ptr<float>(v);
    for (int u = 0; u < in.width_px; ++u) {
      row[u] = static_cast<float>(lo + (hi - lo) * ((u * du + v * dv - t_min) / span));
    }
  }
}

cv::Mat VirtualCameraRenderer::render_empty_table(std::uint64_t seed) const {
  scene::SceneState empty;
  empty.table_size_x = config_.table_markers.table_size_x_m;
  empty.table_size_y = config_.table_markers.table_size_y_m;
  return render(empty, seed);
}

cv::Mat VirtualCameraRenderer::render(const scene::SceneState& scene, std::uint64_t seed) const {
  const Intrinsics& in = config_.intrinsics;
  cv::Mat canvas(in.height_px * kSupersample, in.width_px * kSupersample, CV_8UC3, kFloorColour);
  Rasteriser raster(canvas, camera_);

  const double hx = scene.table_size_x / 2.0;
  const double hy = scene.table_size_y / 2.0;
  raster.fill({{-hx, -hy, 0.0}, {hx, -hy, 0.0}, {hx, hy, 0.0}, {-hx, hy, 0.0}}, kTableColour,
              false);

  // A marker: black square, then its white cells, on the plane z of its carrier.
  const auto draw_marker = [&](int id, double side, const auto& carrier_to_table) {
    const auto bits = marker_bits_.find(id);
    if (bits == marker_bits_.end()) return;
    const int cells = bits->second.rows;
    const double cell = side / cells;
    const double h = side / 2.0;
    raster.fill({carrier_to_table(-h, -h), carrier_to_table(h, -h), carrier_to_table(h, h),
                 carrier_to_table(-h, h)},
                kBlack, false);
    for (int r = 0; r < cells; ++r) {
      for (int c = 0; c < cells; ++c) {
        if (bits->second.at<std::uint8_t>(r, c) == 0) continue;
        const double x0 = -h + c * cell;
        const double y0 = h - r * cell;
        raster.fill({carrier_to_table(x0, y0), carrier_to_table(x0 + cell, y0),
                     carrier_to_table(x0 + cell, y0 - cell), carrier_to_table(x0, y0 - cell)},
                    kWhite, false);
      }
    }
  };

  const TableMarkerLayout& layout = config_.table_markers;
  for (int corner = 0; corner < 4; ++corner) {
    const auto corners = table_marker_corners(layout, corner);
    const Eigen::Vector3d centre = (corners[0] + corners[2]) / 2.0;
    draw_marker(
        layout.corner_ids[static_cast<std::size_t>(corner)], layout.marker_size_m,
        [&](double x, double y) { return Eigen::Vector3d(centre.x() + x, centre.y() + y, 0.0); });
  }

  std::vector<const scene::SceneObject*> order;
  for (const auto& object : scene.objects) order.push_back(&object);
  std::stable_sort(order.begin(), order.end(),
                   [](const auto* a, const auto* b) { return a->height < b->height; });
  for (const scene::SceneObject* object : order) {
    const std::vector<Eigen::Vector2d> local = outline(*object);
    std::vector<Eigen::Vector3d> body;
    std::vector<Eigen::Vector3d> top;
    for (const auto& p : local) {
      body.push_back(to_table(*object, p, 0.0));
      top.push_back(to_table(*object, p, object->height));
    }
    body.insert(body.end(), top.begin(), top.end());
    raster.fill(body, side_colour(*object), true);
    raster.fill(top, kTopFaceColour, false);
    bool corner_id = false;
    for (const int id : layout.corner_ids) corner_id = corner_id || id == object->id;
    if (!corner_id) {
      const double side =
          object_marker_side_m(config_, object->shape, object->size_x, object->size_y);
      draw_marker(object->id, side, [&](double x, double y) {
        return to_table(*object, Eigen::Vector2d(x, y), object->height);
      });
    }
  }

  cv::Mat image;
  cv::resize(canvas, image, cv::Size(in.width_px, in.height_px), 0.0, 0.0, cv::INTER_AREA);
  cv::Mat light;
  image.convertTo(light, CV_32FC3);
  cv::Mat factor;
  cv::merge(std::vector<cv::Mat>{lighting_, lighting_, lighting_}, factor);
  cv::multiply(light, factor, light);
  if (config_.effects.blur_sigma_px > 0.0) {
    cv::GaussianBlur(light, light, cv::Size(0, 0), config_.effects.blur_sigma_px);
  }
  if (config_.effects.noise_sigma > 0.0) {
    cv::Mat noise(light.size(), CV_32FC3);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, config_.effects.noise_sigma);
    light += noise;
  }
  light.convertTo(image, CV_8UC3);
  return image;
}

}  // namespace rhp::hal::camera
