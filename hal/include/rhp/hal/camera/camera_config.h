#pragma once
// The cell's camera: a fixed perspective camera looking down at the table, and the ArUco markers
// the table carries at its corners. One description read by the virtual camera (what it renders),
// by perception (which markers mean what) and by `rhp calibrate`. It lives in the `camera:`
// section of config/camera.yaml; the defaults below are that file's values, except the mount:
// the default is a camera straight above the table centre, the file holds the cell's measured one.
//
// Frames and units: the table frame of rhp/scene/frames.h (origin at the centre of the table top,
// z up); metres, radians, pixels. Pixel coordinates follow OpenCV: (0, 0) is the centre of the
// top-left pixel, u to the right, v down.

#include <array>
#include <cstdint>
#include <string>

#include "rhp/config/reader.h"

namespace rhp::hal::camera {

/// Pinhole intrinsics (no lens distortion: the virtual camera has none, a real one is expected to
/// be undistorted upstream).
struct Intrinsics {
  int width_px = 640;
  int height_px = 480;
  double fx_px = 700.0;
  double fy_px = 700.0;
  double cx_px = 319.5;
  double cy_px = 239.5;
};

/// Where the camera hangs. Position of the optical centre in the table frame, and the deviation
/// of its orientation from the nominal top-down view (optical axis along table -z, image u along
/// table +x, image v along table -y). The rotation applied to the nominal view is
/// Rz(yaw) * Ry(pitch) * Rx(roll), in the table frame.
struct CameraMount {
  double x_m = 0.0;
  double y_m = 0.0;
  double z_m = 1.0;
  double roll_rad = 0.0;
  double pitch_rad = 0.0;
  double yaw_rad = 0.0;
};

/// What the sensor adds to the ideal image (virtual camera only).
struct ImageEffects {
  double noise_sigma = 2.0;    ///< Gaussian pixel noise, grey levels of 0..255
  double blur_sigma_px = 0.7;  ///< Gaussian blur of the optics; 0 = none
  /// Illumination: a linear gradient across the image from light_min to light_max (factors on
  /// the surfaces' brightness), rising along light_direction_rad (0 = towards +u).
  double light_min = 0.75;
  double light_max = 1.05;
  double light_direction_rad = 0.6;
};

/// The four ArUco markers stuck on the table top, one in each corner, unrotated (marker x along
/// table x). Corner order: (-x,-y), (+x,-y), (+x,+y), (-x,+y).
struct TableMarkerLayout {
  std::string dictionary = "4x4_50";  ///< ArUco predefined dictionary: 4x4_50 | 5x5_50 | 6x6_50
  std::array<int, 4> corner_ids{46, 47, 48, 49};
  double marker_size_m = 0.04;  ///< side of the black square
  double inset_m = 0.025;       ///< from each table edge to the marker's centre
  double table_size_x_m = 0.6;
  double table_size_y_m = 0.6;
};

struct CameraConfig {
  Intrinsics intrinsics;
  CameraMount mount;
  double rate_hz = 30.0;
  ImageEffects effects;
  TableMarkerLayout table_markers;
  /// Side of an object's marker as a share of the largest square its top face holds (a box's
  /// shorter side, a cylinder's diameter / sqrt 2); the rest is the marker's white margin. A
  /// cylinder's square is small (a 3 cm cylinder's marker has 2.6 px cells at 640x480), so its
  /// cells, not its margin, limit detection: measured on 300 random layouts, cylinder fractions
  /// 0.8 / 0.9 / 0.95 detected 97.8 / 99.3 / 100% of objects.
  double box_marker_fraction = 0.9;
  double cylinder_marker_fraction = 0.95;
};

/// Reads a `camera:` section; every key optional (defaults above), every value range-checked,
/// unknown keys refused. Throws config::ConfigError naming key, value and allowed range.
[[nodiscard]] CameraConfig read_camera_config(const config::Reader& camera_section);
/// The `camera:` section of a file (config/camera.yaml).
[[nodiscard]] CameraConfig load_camera_config(const std::string& path);

/// The OpenCV predefined-dictionary enum value of a TableMarkerLayout::dictionary name; throws
/// std::invalid_argument for another name.
[[nodiscard]] int aruco_dictionary_id(const std::string& name);
/// Largest marker id of a dictionary name (49 for the *_50 dictionaries).
[[nodiscard]] int aruco_max_id(const std::string& name);

}  // namespace rhp::hal::camera
