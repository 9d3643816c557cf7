#pragma once
// The virtual camera's image formation: what the cell's fixed top-down camera sees of a scene.
//
// Drawn: the floor, the table top with an ArUco marker in each corner (TableMarkerLayout), and
// each object as its visible sides plus its top face at its height (true perspective: a tall
// object's top is larger and shifted outwards), the top face white with the ArUco marker whose id
// is the object's SceneObject::id, laid along the object's local axes (marker_geometry.h).
// Objects are painted lowest first. Then the optics and sensor: a lighting gradient, Gaussian
// blur, Gaussian noise (ImageEffects). The gripper is not drawn.
//
// The geometry is rasterised at kSupersample times the resolution and area-averaged down, so
// edges are anti-aliased and sub-pixel positions survive (perception measures corners to a
// fraction of a pixel). Deterministic: the same scene and seed give the same image.

#include <cstdint>
#include <map>
#include <opencv2/core.hpp>

#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/pinhole_camera.h"
#include "rhp/scene/scene.h"

namespace rhp::hal::camera {

class VirtualCameraRenderer {
 public:
  static constexpr int kSupersample = 3;

  /// Throws std::invalid_argument if the dictionary name is unknown.
  explicit VirtualCameraRenderer(const CameraConfig& config);

  /// The image (CV_8UC3, BGR, intrinsics' resolution) of `scene`; `seed` drives the noise.
  /// Objects whose id is outside the dictionary (0..49) or equals a corner marker's id are drawn
  /// without a marker.
  [[nodiscard]] cv::Mat render(const scene::SceneState& scene, std::uint64_t seed) const;
  /// The empty table (no objects), as `rhp calibrate` sees it.
  [[nodiscard]] cv::Mat render_empty_table(std::uint64_t seed) const;

  [[nodiscard]] const PinholeCamera& camera() const { return camera_; }
  [[nodiscard]] const CameraConfig& config() const { return config_; }

 private:
  CameraConfig config_;
  PinholeCamera camera_;
  int dictionary_id_ = 0;
  std::map<int, cv::Mat> marker_bits_;  ///< id -> (bits + 2) square CV_8U, 0 black / 255 white
  cv::Mat lighting_;                    ///< CV_32F factor per pixel
};

}  // namespace rhp::hal::camera
