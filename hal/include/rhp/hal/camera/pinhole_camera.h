#pragma once
// A calibrated pinhole camera in the table frame: projects table-frame points to pixels and casts
// pixels back onto horizontal planes (the table top, an object's top face at its height).

#include <Eigen/Core>
#include <optional>

#include "rhp/hal/camera/camera_config.h"

namespace rhp::hal::camera {

class PinholeCamera {
 public:
  PinholeCamera() = default;
  /// `table_from_camera` maps camera-frame directions (x right, y down, z along the optical axis)
  /// to table-frame directions; `position_m` is the optical centre in the table frame.
  PinholeCamera(const Intrinsics& intrinsics, const Eigen::Matrix3d& table_from_camera,
                const Eigen::Vector3d& position_m);
  /// The camera a CameraMount describes.
  [[nodiscard]] static PinholeCamera from_mount(const Intrinsics& intrinsics,
                                                const CameraMount& mount);

  /// Pixel of a table-frame point; nullopt if the point is not in front of the camera.
  [[nodiscard]] std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& point_m) const;
  /// Where the ray through `pixel` meets the horizontal plane z = `plane_z_m` (table frame);
  /// nullopt if the ray runs parallel to it or meets it behind the camera.
  [[nodiscard]] std::optional<Eigen::Vector3d> cast_to_plane(const Eigen::Vector2d& pixel,
                                                             double plane_z_m) const;

  [[nodiscard]] const Intrinsics& intrinsics() const { return intrinsics_; }
  [[nodiscard]] const Eigen::Matrix3d& table_from_camera() const { return table_from_camera_; }
  [[nodiscard]] const Eigen::Vector3d& position_m() const { return position_m_; }

 private:
  Intrinsics intrinsics_;
  Eigen::Matrix3d table_from_camera_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d position_m_ = Eigen::Vector3d::Zero();
};

}  // namespace rhp::hal::camera
