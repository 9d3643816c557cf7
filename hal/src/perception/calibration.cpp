#include "rhp/hal/perception/calibration.h"

#include <Eigen/Dense>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <set>
#include <sstream>

#include "rhp/config/reader.h"
#include "rhp/hal/camera/marker_geometry.h"
#include "rhp/hal/perception/marker_perception.h"

namespace rhp::hal::perception {
namespace {

cv::Matx33d camera_matrix(const camera::Intrinsics& in) {
  return {in.fx_px, 0.0, in.cx_px, 0.0, in.fy_px, in.cy_px, 0.0, 0.0, 1.0};
}

/// The homography that maps pixels to table-plane points under a camera model: a pixel's ray
/// meets z = 0 at position + s * R * K^-1 (u, v, 1).
Eigen::Matrix3d homography_from_camera(const camera::PinholeCamera& camera) {
  Eigen::Matrix3d k_matrix;
  cv::cv2eigen(cv::Mat(camera_matrix(camera.intrinsics())), k_matrix);
  // Table point X on z = 0 relates to the pixel by  p ~ K R^T (X - C); with X = (x, y, 0):
  // p ~ K R^T [e1 e2 -C] (x, y, 1). The homography image -> table is the inverse of that.
  const Eigen::Matrix3d rt = camera.table_from_camera().transpose();
  Eigen::Matrix3d table_to_image;
  table_to_image.col(0) = k_matrix * rt.col(0);
  table_to_image.col(1) = k_matrix * rt.col(1);
  table_to_image.col(2) = -(k_matrix * rt * camera.position_m());
  Eigen::Matrix3d h = table_to_image.inverse();
  return h / h(2, 2);
}

std::string join(const double* values, int count) {
  std::ostringstream out;
  out << std::setprecision(17) << "[";
  for (int k = 0; k < count; ++k) out << (k ? ", " : "") << values[k];
  out << "]";
  return out.str();
}

/// A required sequence of `count` numbers.
std::vector<double> required_numbers(const config::Reader& r, const std::string& key, double min,
                                     double max, std::size_t count) {
  if (!r.has(key)) throw r.error(key, "is required (" + std::to_string(count) + " numbers)");
  return r.numbers(key, {}, min, max, count);
}

Eigen::Matrix3d read_matrix(const config::Reader& r, const std::string& key) {
  const std::vector<double> v = required_numbers(r, key, -1e9, 1e9, 9);
  Eigen::Matrix3d m;
  for (int k = 0; k < 9; ++k) m(k / 3, k % 3) = v[static_cast<std::size_t>(k)];
  return m;
}

}  // namespace

CameraCalibration calibration_from_camera(const camera::PinholeCamera& camera) {
  CameraCalibration c;
  c.intrinsics = camera.intrinsics();
  c.table_from_camera = camera.table_from_camera();
  c.camera_position_m = camera.position_m();
  c.image_to_table = homography_from_camera(camera);
  return c;
}

CameraCalibration calibrate_from_frames(const std::vector<cv::Mat>& frames,
                                        const camera::Intrinsics& intrinsics,
                                        const camera::TableMarkerLayout& layout) {
  const int dictionary_id = camera::aruco_dictionary_id(layout.dictionary);
  std::vector<cv::Point3d> table_points;
  std::vector<cv::Point2d> image_points;
  std::set<int> corners_seen;
  int frames_used = 0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const cv::Mat& frame = frames[f];
    if (frame.cols != intrinsics.width_px || frame.rows != intrinsics.height_px) {
      std::ostringstream what;
      what << "calibration frame " << f << " is " << frame.cols << "x" << frame.rows
           << ", the camera's intrinsics are for " << intrinsics.width_px << "x"
           << intrinsics.height_px;
      throw CalibrationError(what.str());
    }
    const MarkerDetection detection = detect_markers(frame, dictionary_id);
    bool used = false;
    for (int corner = 0; corner < 4; ++corner) {
      const int id = layout.corner_ids[static_cast<std::size_t>(corner)];
      int seen = 0;
      std::size_t index = 0;
      for (std::size_t k = 0; k < detection.ids.size(); ++k) {
        if (detection.ids[k] == id) {
          ++seen;
          index = k;
        }
      }
      if (seen != 1) continue;  // absent, or ambiguous: a duplicate id cannot be placed
      const auto corners = camera::table_marker_corners(layout, corner);
      for (std::size_t k = 0; k < 4; ++k) {
        table_points.emplace_back(corners[k].x(), corners[k].y(), 0.0);
        image_points.emplace_back(detection.corners[index][k].x, detection.corners[index][k].y);
      }
      corners_seen.insert(corner);
      used = true;
    }
    frames_used += used ? 1 : 0;
  }
  if (corners_seen.size() < 2) {
    std::ostringstream what;
    what << "calibration needs at least two of the table's corner markers (ids "
         << layout.corner_ids[0] << ", " << layout.corner_ids[1] << ", " << layout.corner_ids[2]
         << ", " << layout.corner_ids[3] << ", dictionary " << layout.dictionary << "); "
         << corners_seen.size() << " seen in " << frames.size() << " frame(s)";
    throw CalibrationError(what.str());
  }
  const cv::Matx33d k_matrix = camera_matrix(intrinsics);
  cv::Mat rvec;
  cv::Mat tvec;
  if (!cv::solvePnP(table_points, image_points, k_matrix, cv::noArray(), rvec, tvec, false,
                    cv::SOLVEPNP_IPPE)) {
    throw CalibrationError("calibration: no camera pose fits the corner markers (PnP failed)");
  }
  cv::solvePnPRefineLM(table_points, image_points, k_matrix, cv::noArray(), rvec, tvec);
  cv::Mat rotation_cv;
  cv::Rodrigues(rvec, rotation_cv);
  Eigen::Matrix3d camera_from_table;
  Eigen::Vector3d translation;
  cv::cv2eigen(rotation_cv, camera_from_table);
  cv::cv2eigen(tvec, translation);

  CameraCalibration c;
  c.intrinsics = intrinsics;
  c.table_from_camera = camera_from_table.transpose();
  c.camera_position_m = -(camera_from_table.transpose() * translation);
  c.image_to_table = homography_from_camera(c.camera());
  c.frames_used = frames_used;
  c.corners_used = static_cast<int>(table_points.size());
  std::vector<cv::Point2d> reprojected;
  cv::projectPoints(table_points, rvec, tvec, k_matrix, cv::noArray(), reprojected);
  double sum_squares = 0.0;
  for (std::size_t k = 0; k < reprojected.size(); ++k) {
    const cv::Point2d d = reprojected[k] - image_points[k];
    sum_squares += d.dot(d);
  }
  c.rms_reprojection_px = std::sqrt(sum_squares / static_cast<double>(reprojected.size()));
  return c;
}

void save_calibration(const CameraCalibration& c, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw CalibrationError("cannot write calibration file '" + path + "'");
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> rotation = c.table_from_camera;
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> homography = c.image_to_table;
  const camera::Intrinsics& in = c.intrinsics;
  out << std::setprecision(17);
  out << "# Camera-to-table calibration (rhp calibrate). Table frame: origin at the table top's\n"
         "# centre, z up; metres. table_from_camera: camera directions (x right, y down, z along\n"
         "# the optical axis) to table directions, row-major. image_to_table: pixel (u, v, 1) to\n"
         "# table-plane (x, y, 1) up to scale, row-major.\n";
  out << "calibration:\n";
  out << "  intrinsics: {width_px: " << in.width_px << ", height_px: " << in.height_px
      << ", fx_px: " << in.fx_px << ", fy_px: " << in.fy_px << ", cx_px: " << in.cx_px
      << ", cy_px: " << in.cy_px << "}\n";
  out << "  table_from_camera: " << join(rotation.data(), 9) << "\n";
  out << "  camera_position_m: " << join(c.camera_position_m.data(), 3) << "\n";
  out << "  image_to_table: " << join(homography.data(), 9) << "\n";
  out << "  rms_reprojection_px: " << c.rms_reprojection_px << "\n";
  out << "  frames_used: " << c.frames_used << "\n";
  out << "  corners_used: " << c.corners_used << "\n";
  if (!out) throw CalibrationError("writing calibration file '" + path + "' failed");
}

CameraCalibration load_calibration(const std::string& path) {
  const config::Reader r = config::Reader::load_file(path).section("calibration");
  r.reject_unknown_keys({"intrinsics", "table_from_camera", "camera_position_m", "image_to_table",
                         "rms_reprojection_px", "frames_used", "corners_used"});
  CameraCalibration c;
  const config::Reader in = r.section("intrinsics");
  in.reject_unknown_keys({"width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px"});
  c.intrinsics.width_px = in.required_integer("width_px", 64, 4096);
  c.intrinsics.height_px = in.required_integer("height_px", 48, 4096);
  c.intrinsics.fx_px = in.required_number("fx_px", 50.0, 20000.0);
  c.intrinsics.fy_px = in.required_number("fy_px", 50.0, 20000.0);
  c.intrinsics.cx_px = in.required_number("cx_px", 0.0, c.intrinsics.width_px - 1.0);
  c.intrinsics.cy_px = in.required_number("cy_px", 0.0, c.intrinsics.height_px - 1.0);
  c.table_from_camera = read_matrix(r, "table_from_camera");
  const Eigen::Matrix3d error =
      c.table_from_camera.transpose() * c.table_from_camera - Eigen::Matrix3d::Identity();
  if (error.cwiseAbs().maxCoeff() > 1e-6 || c.table_from_camera.determinant() < 0.0) {
    throw r.error("table_from_camera", "is not a rotation (orthonormal, determinant +1)");
  }
  const std::vector<double> position = required_numbers(r, "camera_position_m", -10.0, 10.0, 3);
  c.camera_position_m = Eigen::Vector3d(position[0], position[1], position[2]);
  if (c.camera_position_m.z() <= 0.0) {
    throw r.error("camera_position_m", "z " + std::to_string(c.camera_position_m.z()) +
                                           " is not above the table top (must be > 0)");
  }
  c.image_to_table = read_matrix(r, "image_to_table");
  c.rms_reprojection_px = r.number("rms_reprojection_px", 0.0, 0.0, 1e6);
  c.frames_used = r.integer("frames_used", 0, 0, 1 << 30);
  c.corners_used = r.integer("corners_used", 0, 0, 1 << 30);
  return c;
}

}  // namespace rhp::hal::perception
