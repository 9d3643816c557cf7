#include "rhp/hal/camera/camera_config.h"

#include <opencv2/aruco.hpp>
#include <sstream>
#include <stdexcept>

namespace rhp::hal::camera {
namespace {

constexpr double kPi = 3.14159265358979323846;
const std::vector<std::string> kDictionaries{"4x4_50", "5x5_50", "6x6_50"};

Intrinsics read_intrinsics(const config::Reader& r) {
  r.reject_unknown_keys({"width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px"});
  Intrinsics i;
  i.width_px = r.integer("width_px", i.width_px, 64, 4096);
  i.height_px = r.integer("height_px", i.height_px, 48, 4096);
  // The principal point defaults to the image centre of whatever resolution was chosen.
  i.cx_px = (i.width_px - 1) / 2.0;
  i.cy_px = (i.height_px - 1) / 2.0;
  i.fx_px = r.number("fx_px", i.fx_px, 50.0, 20000.0);
  i.fy_px = r.number("fy_px", i.fy_px, 50.0, 20000.0);
  i.cx_px = r.number("cx_px", i.cx_px, 0.0, i.width_px - 1.0);
  i.cy_px = r.number("cy_px", i.cy_px, 0.0, i.height_px - 1.0);
  return i;
}

CameraMount read_mount(const config::Reader& r) {
  r.reject_unknown_keys({"x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"});
  CameraMount m;
  m.x_m = r.number("x_m", m.x_m, -2.0, 2.0);
  m.y_m = r.number("y_m", m.y_m, -2.0, 2.0);
  // Above the tallest object (0.06 m) with room to spare; below a ceiling.
  m.z_m = r.number("z_m", m.z_m, 0.3, 5.0);
  // The model is a top-down camera: a tilt beyond ~17 degrees is another camera set-up.
  m.roll_rad = r.number("roll_rad", m.roll_rad, -0.3, 0.3);
  m.pitch_rad = r.number("pitch_rad", m.pitch_rad, -0.3, 0.3);
  m.yaw_rad = r.number("yaw_rad", m.yaw_rad, -kPi, kPi);
  return m;
}

ImageEffects read_effects(const config::Reader& r) {
  r.reject_unknown_keys(
      {"noise_sigma", "blur_sigma_px", "light_min", "light_max", "light_direction_rad"});
  ImageEffects e;
  e.noise_sigma = r.number("noise_sigma", e.noise_sigma, 0.0, 50.0);
  e.blur_sigma_px = r.number("blur_sigma_px", e.blur_sigma_px, 0.0, 10.0);
  e.light_min = r.number("light_min", e.light_min, 0.05, 2.0);
  e.light_max = r.number("light_max", e.light_max, 0.05, 2.0);
  e.light_direction_rad = r.number("light_direction_rad", e.light_direction_rad, -kPi, kPi);
  if (e.light_min > e.light_max) {
    std::ostringstream what;
    what << "value " << e.light_min << " must not exceed light_max (" << e.light_max << ")";
    throw r.error("light_min", what.str());
  }
  return e;
}

TableMarkerLayout read_table_markers(const config::Reader& r) {
  r.reject_unknown_keys(
      {"dictionary", "corner_ids", "marker_size_m", "inset_m", "table_size_x_m", "table_size_y_m"});
  TableMarkerLayout t;
  t.dictionary = r.choice("dictionary", t.dictionary, kDictionaries);
  const int max_id = aruco_max_id(t.dictionary);
  const std::vector<double> ids =
      r.numbers("corner_ids", {t.corner_ids.begin(), t.corner_ids.end()}, 0.0, max_id, 4);
  for (std::size_t k = 0; k < 4; ++k) {
    if (ids[k] != static_cast<double>(static_cast<int>(ids[k]))) {
      throw r.error("corner_ids", "value " + std::to_string(ids[k]) + " is not an integer id");
    }
    t.corner_ids[k] = static_cast<int>(ids[k]);
    for (std::size_t j = 0; j < k; ++j) {
      if (t.corner_ids[j] == t.corner_ids[k]) {
        throw r.error("corner_ids", "id " + std::to_string(t.corner_ids[k]) +
                                        " appears twice: the four "
                                        "corner markers need distinct ids");
      }
    }
  }
  t.table_size_x_m = r.number("table_size_x_m", t.table_size_x_m, 0.1, 3.0);
  t.table_size_y_m = r.number("table_size_y_m", t.table_size_y_m, 0.1, 3.0);
  t.marker_size_m = r.number("marker_size_m", t.marker_size_m, 0.01, 0.3);
  const double half_smaller_side = std::min(t.table_size_x_m, t.table_size_y_m) / 2.0;
  // The marker must lie on the table: inset at least half its side, at most to the centre.
  t.inset_m = r.number("inset_m", t.inset_m, t.marker_size_m / 2.0, half_smaller_side);
  return t;
}

}  // namespace

int aruco_dictionary_id(const std::string& name) {
  if (name == "4x4_50") return cv::aruco::DICT_4X4_50;
  if (name == "5x5_50") return cv::aruco::DICT_5X5_50;
  if (name == "6x6_50") return cv::aruco::DICT_6X6_50;
  throw std::invalid_argument("ArUco dictionary '" + name +
                              "' is not one of 4x4_50, 5x5_50, 6x6_50");
}

int aruco_max_id(const std::string& name) {
  (void)aruco_dictionary_id(name);
  return 49;
}

CameraConfig read_camera_config(const config::Reader& r) {
  r.reject_unknown_keys({"intrinsics", "mount", "rate_hz", "effects", "table_markers",
                         "box_marker_fraction", "cylinder_marker_fraction"});
  CameraConfig c;
  c.intrinsics = read_intrinsics(r.optional_section("intrinsics"));
  c.mount = read_mount(r.optional_section("mount"));
  c.rate_hz = r.number("rate_hz", c.rate_hz, 1.0, 240.0);
  c.effects = read_effects(r.optional_section("effects"));
  c.table_markers = read_table_markers(r.optional_section("table_markers"));
  c.box_marker_fraction = r.number("box_marker_fraction", c.box_marker_fraction, 0.3, 0.95);
  c.cylinder_marker_fraction =
      r.number("cylinder_marker_fraction", c.cylinder_marker_fraction, 0.3, 1.0);
  return c;
}

CameraConfig load_camera_config(const std::string& path) {
  return read_camera_config(config::Reader::load_file(path).section("camera"));
}

}  // namespace rhp::hal::camera
