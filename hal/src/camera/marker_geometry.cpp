#include "rhp/hal/camera/marker_geometry.h"

#include <algorithm>
#include <cmath>

namespace rhp::hal::camera {

std::array<Eigen::Vector3d, 4> table_marker_corners(const TableMarkerLayout& layout, int corner) {
  static constexpr std::array<std::array<double, 2>, 4> kCornerSigns{
      {{-1.0, -1.0}, {1.0, -1.0}, {1.0, 1.0}, {-1.0, 1.0}}};
  const auto& sign = kCornerSigns[static_cast<std::size_t>(corner)];
  const double centre_x = sign[0] * (layout.table_size_x_m / 2.0 - layout.inset_m);
  const double centre_y = sign[1] * (layout.table_size_y_m / 2.0 - layout.inset_m);
  std::array<Eigen::Vector3d, 4> corners;
  for (std::size_t k = 0; k < 4; ++k) {
    corners[k] =
        Eigen::Vector3d(centre_x + kMarkerCornerSigns[k][0] * layout.marker_size_m / 2.0,
                        centre_y + kMarkerCornerSigns[k][1] * layout.marker_size_m / 2.0, 0.0);
  }
  return corners;
}

double object_marker_side_m(const CameraConfig& config, scene::ShapeKind shape, double size_x,
                            double size_y) {
  if (shape == scene::ShapeKind::kBox) return config.box_marker_fraction * std::min(size_x, size_y);
  return config.cylinder_marker_fraction * std::min(size_x, size_y) / std::sqrt(2.0);
}

}  // namespace rhp::hal::camera
