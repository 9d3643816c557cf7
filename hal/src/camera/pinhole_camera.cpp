#include "rhp/hal/camera/pinhole_camera.h"

#include <Eigen/Geometry>
#include <cmath>

namespace rhp::hal::camera {

PinholeCamera::PinholeCamera(const Intrinsics& intrinsics, const Eigen::Matrix3d& table_from_camera,
                             const Eigen::Vector3d& position_m)
    : intrinsics_(intrinsics), table_from_camera_(table_from_camera), position_m_(position_m) {}

PinholeCamera PinholeCamera::from_mount(const Intrinsics& intrinsics, const CameraMount& mount) {
  // Nominal top-down view: camera x = table x, camera y (image down) = table -y, optical axis
  // (camera z) = table -z.
  Eigen::Matrix3d nominal;
  nominal << 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0;
  const Eigen::Matrix3d tilt = (Eigen::AngleAxisd(mount.yaw_rad, Eigen::Vector3d::UnitZ()) *
                                Eigen::AngleAxisd(mount.pitch_rad, Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(mount.roll_rad, Eigen::Vector3d::UnitX()))
                                   .toRotationMatrix();
  return PinholeCamera(intrinsics, tilt * nominal,
                       Eigen::Vector3d(mount.x_m, mount.y_m, mount.z_m));
}

std::optional<Eigen::Vector2d> PinholeCamera::project(const Eigen::Vector3d& point_m) const {
  const Eigen::Vector3d in_camera = table_from_camera_.transpose() * (point_m - position_m_);
  if (in_camera.z() <= 1e-9) return std::nullopt;
  return Eigen::Vector2d(intrinsics_.fx_px * in_camera.x() / in_camera.z() + intrinsics_.cx_px,
                         intrinsics_.fy_px * in_camera.y() / in_camera.z() + intrinsics_.cy_px);
}

std::optional<Eigen::Vector3d> PinholeCamera::cast_to_plane(const Eigen::Vector2d& pixel,
                                                            double plane_z_m) const {
  const Eigen::Vector3d ray_camera((pixel.x() - intrinsics_.cx_px) / intrinsics_.fx_px,
                                   (pixel.y() - intrinsics_.cy_px) / intrinsics_.fy_px, 1.0);
  const Eigen::Vector3d ray = table_from_camera_ * ray_camera;
  if (std::abs(ray.z()) < 1e-12) return std::nullopt;
  const double distance = (plane_z_m - position_m_.z()) / ray.z();
  if (distance <= 0.0) return std::nullopt;
  return position_m_ + distance * ray;
}

}  // namespace rhp::hal::camera
