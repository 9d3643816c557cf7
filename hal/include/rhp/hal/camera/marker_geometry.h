#pragma once
// Where the markers lie: the one definition the virtual camera draws from and perception and
// calibration measure against. ArUco reports a marker's corners in the order top-left, top-right,
// bottom-right, bottom-left of the marker image; a marker is laid with its image's right along
// its carrier's local +x and its image's top along local +y, so corner k sits at
// kMarkerCornerSigns[k] * side / 2 in the carrier's frame.

#include <Eigen/Core>
#include <array>

#include "rhp/hal/camera/camera_config.h"
#include "rhp/scene/scene.h"

namespace rhp::hal::camera {

inline constexpr std::array<std::array<double, 2>, 4> kMarkerCornerSigns{
    {{-1.0, 1.0}, {1.0, 1.0}, {1.0, -1.0}, {-1.0, -1.0}}};

/// The four corners (ArUco order) of table corner marker `corner` (0..3, TableMarkerLayout's
/// corner order), on the table top (z = 0).
[[nodiscard]] std::array<Eigen::Vector3d, 4> table_marker_corners(const TableMarkerLayout& layout,
                                                                  int corner);
/// Side of the marker on an object's top face (m): the shape's marker fraction (CameraConfig) of
/// the largest square the face holds.
[[nodiscard]] double object_marker_side_m(const CameraConfig& config, scene::ShapeKind shape,
                                          double size_x, double size_y);

}  // namespace rhp::hal::camera
