#pragma once
// The camera-to-table calibration: the camera's intrinsics (given), its pose in the table frame
// and the image -> table-plane homography, measured from the table's corner markers
// (TableMarkerLayout) in frames of the empty table. Written by `rhp calibrate`, read by
// perception.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/pinhole_camera.h"

namespace rhp::hal::perception {

class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CameraCalibration {
  camera::Intrinsics intrinsics;
  /// Camera-frame directions to table-frame directions (camera x right, y down, z forward).
  Eigen::Matrix3d table_from_camera = Eigen::Matrix3d::Identity();
  Eigen::Vector3d camera_position_m = Eigen::Vector3d::Zero();  ///< optical centre, table frame
  /// Pixel (u, v, 1) -> table-plane point (x, y, 1) up to scale, on z = 0.
  Eigen::Matrix3d image_to_table = Eigen::Matrix3d::Identity();
  double rms_reprojection_px = 0.0;  ///< of the corner-marker corners used
  int frames_used = 0;
  int corners_used = 0;  ///< marker corners (4 per detected marker per frame)

  [[nodiscard]] camera::PinholeCamera camera() const {
    return camera::PinholeCamera(intrinsics, table_from_camera, camera_position_m);
  }
};

/// The calibration a known camera model implies (the virtual camera's ground truth).
[[nodiscard]] CameraCalibration calibration_from_camera(const camera::PinholeCamera& camera);

/// Measures the calibration from frames of the empty table: detects the corner markers in every
/// frame and solves one camera pose (PnP, no distortion) over all their corners, so that more
/// frames average the noise. Frames may be BGR or grey. Throws CalibrationError if fewer than two
/// distinct corner markers were seen over all frames, or if the frames' size is not the
/// intrinsics' resolution.
[[nodiscard]] CameraCalibration calibrate_from_frames(const std::vector<cv::Mat>& frames,
                                                      const camera::Intrinsics& intrinsics,
                                                      const camera::TableMarkerLayout& layout);

/// Writes a `calibration:` YAML file (throws CalibrationError if it cannot be written).
void save_calibration(const CameraCalibration& calibration, const std::string& path);
/// Reads what save_calibration wrote; validated (config::ConfigError names key and value; a
/// rotation that is not orthonormal is refused).
[[nodiscard]] CameraCalibration load_calibration(const std::string& path);

}  // namespace rhp::hal::perception
