#include "rhp/hal/perception/marker_perception.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "rhp/hal/camera/marker_geometry.h"

namespace rhp::hal::perception {
namespace {

/// Relative disagreement of sides and diagonals at which confidence reaches 0.
// Measured on rendered frames: with no confidence floor at all, the worst of 570 accepted objects
// was 0.8 mm and 0.033 rad off, and markers at 10-15% disagreement were as accurate as the rest.
constexpr double kShapeErrorAtZeroConfidence = 0.4;

std::string format(double value, int precision = 3) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(precision);
  out << value;
  return out.str();
}

}  // namespace

MarkerDetection detect_markers(const cv::Mat& image, int dictionary_id) {
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else {
    grey = image;
  }
  static const cv::Ptr<cv::aruco::DetectorParameters> kParameters = [] {
    cv::Ptr<cv::aruco::DetectorParameters> p = cv::aruco::DetectorParameters::create();
    // Sub-pixel corners: object markers are 15-30 px wide (cells of 2.5-5 px), a pixel there is
    // 1.4 mm on the table. A window of 2 px stays inside one cell: measured on rendered frames,
    // corner error RMS 0.12 px against 0.53 px with a 3 px window and 0.68 px unrefined.
    p->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
    p->cornerRefinementWinSize = 2;
    p->cornerRefinementMaxIterations = 30;
    p->cornerRefinementMinAccuracy = 0.01;
    // Small markers: sample 8 px per cell when reading the bits and ignore a quarter of each
    // cell's margin (blurred cell borders). Measured on 200 random layouts: 98.4% of objects
    // detected against 84.6% with OpenCV's defaults (4 px, 0.13), latency unchanged.
    p->perspectiveRemovePixelPerCell = 8;
    p->perspectiveRemoveIgnoredMarginPerCell = 0.25;
    return p;
  }();
  const cv::Ptr<cv::aruco::Dictionary> dictionary =
      cv::aruco::getPredefinedDictionary(dictionary_id);
  MarkerDetection detection;
  cv::aruco::detectMarkers(grey, dictionary, detection.corners, detection.ids, kParameters);
  return detection;
}

ObjectRegistry registry_from_scene(const scene::SceneState& scene) {
  ObjectRegistry registry;
  for (const scene::SceneObject& o : scene.objects) {
    registry[o.id] = ObjectSpec{o.shape, o.size_x, o.size_y, o.height, o.is_target};
  }
  return registry;
}

PerceptionConfig read_perception_config(const config::Reader& r) {
  r.reject_unknown_keys({"max_speed_mps", "position_noise_m", "off_table_margin_m",
                         "max_table_reprojection_px", "min_confidence"});
  PerceptionConfig c;
  c.max_speed_mps = r.number("max_speed_mps", c.max_speed_mps, 0.01, 10.0);
  c.position_noise_m = r.number("position_noise_m", c.position_noise_m, 0.0, 0.1);
  c.off_table_margin_m = r.number("off_table_margin_m", c.off_table_margin_m, -0.1, 0.2);
  c.max_table_reprojection_px =
      r.number("max_table_reprojection_px", c.max_table_reprojection_px, 0.1, 50.0);
  c.min_confidence = r.number("min_confidence", c.min_confidence, 0.0, 1.0);
  return c;
}

PerceptionConfig load_perception_config(const std::string& path) {
  return read_perception_config(config::Reader::load_file(path).optional_section("perception"));
}

const char* to_string(ProblemKind kind) {
  switch (kind) {
    case ProblemKind::kLostObject:
      return "lost-object";
    case ProblemKind::kDuplicateMarker:
      return "duplicate-marker";
    case ProblemKind::kOffTable:
      return "off-table";
    case ProblemKind::kTooFast:
      return "too-fast";
    case ProblemKind::kLowConfidence:
      return "low-confidence";
    case ProblemKind::kUnknownMarker:
      return "unknown-marker";
    case ProblemKind::kTableMarkersMissing:
      return "table-markers-missing";
    case ProblemKind::kCameraMoved:
      return "camera-moved";
    case ProblemKind::kBadFrame:
      return "bad-frame";
  }
  return "unknown";
}

bool is_blocking(ProblemKind kind) {
  // A stray marker in view (a tag on a tool, a sticker) says nothing about the registered
  // objects; every other problem means the scene may be wrong or incomplete.
  return kind != ProblemKind::kUnknownMarker;
}

bool ObservedScene::trustworthy() const {
  for (const PerceptionProblem& p : problems) {
    if (is_blocking(p.kind)) return false;
  }
  return std::any_of(scene.objects.begin(), scene.objects.end(),
                     [](const scene::SceneObject& o) { return o.is_target; });
}

MarkerPerception::MarkerPerception(PerceptionConfig config, camera::TableMarkerLayout layout,
                                   CameraCalibration calibration, ObjectRegistry registry)
    : config_(config),
      layout_(std::move(layout)),
      calibration_(calibration),
      camera_(calibration.camera()),
      dictionary_id_(camera::aruco_dictionary_id(layout_.dictionary)) {
  set_registry(std::move(registry));
}

void MarkerPerception::set_registry(ObjectRegistry registry) {
  const int max_id = camera::aruco_max_id(layout_.dictionary);
  for (const auto& [id, spec] : registry) {
    if (id < 0 || id > max_id) {
      throw std::invalid_argument("object marker id " + std::to_string(id) +
                                  " is outside the dictionary " + layout_.dictionary + " (0.." +
                                  std::to_string(max_id) + ")");
    }
    if (std::find(layout_.corner_ids.begin(), layout_.corner_ids.end(), id) !=
        layout_.corner_ids.end()) {
      throw std::invalid_argument("object marker id " + std::to_string(id) +
                                  " is a table corner marker's id");
    }
    if (!(spec.height > 0.0) || !(spec.size_x > 0.0) || !(spec.size_y > 0.0)) {
      throw std::invalid_argument("object marker id " + std::to_string(id) +
                                  ": sizes and height must be positive");
    }
  }
  registry_ = std::move(registry);
  reset();
}

void MarkerPerception::reset() {
  tracks_.clear();
}

ObservedScene MarkerPerception::observe(const camera::Frame& frame) {
  ObservedScene out;
  out.capture_ns = frame.capture_ns;
  out.sequence = frame.sequence;
  out.scene.table_size_x = layout_.table_size_x_m;
  out.scene.table_size_y = layout_.table_size_y_m;
  const camera::Intrinsics& in = calibration_.intrinsics;
  if (frame.image.empty() || frame.image.cols != in.width_px || frame.image.rows != in.height_px ||
      frame.image.depth() != CV_8U ||
      (frame.image.channels() != 1 && frame.image.channels() != 3)) {
    out.problems.push_back(PerceptionProblem{
        ProblemKind::kBadFrame, -1,
        "frame " + std::to_string(frame.image.cols) + "x" + std::to_string(frame.image.rows) +
            " with " + std::to_string(frame.image.channels()) +
            " channel(s): perception needs 8-bit grey or "
            "BGR at the calibrated " +
            std::to_string(in.width_px) + "x" + std::to_string(in.height_px)});
    return out;
  }
  MarkerDetection detection = detect_markers(frame.image, dictionary_id_);
  std::map<int, std::vector<std::size_t>> by_id;
  for (std::size_t k = 0; k < detection.ids.size(); ++k) by_id[detection.ids[k]].push_back(k);
  const bool any_missing = std::any_of(registry_.begin(), registry_.end(), [&](const auto& entry) {
    return by_id.count(entry.first) == 0;
  });
  if (any_missing) {
    // Second look at twice the resolution, for registered markers the first pass missed: the
    // markers of 2.5-3 px per cell (3 cm objects) are read more reliably upsampled (with object
    // markers of 0.9 of a cylinder's square: 98.4% of objects found without it, 99.3% with it).
    // Costs about four first passes, and only on frames that miss an object.
    cv::Mat upsampled;
    cv::resize(frame.image, upsampled, cv::Size(), 2.0, 2.0, cv::INTER_LINEAR);
    const MarkerDetection fine = detect_markers(upsampled, dictionary_id_);
    for (std::size_t k = 0; k < fine.ids.size(); ++k) {
      const int id = fine.ids[k];
      if (registry_.count(id) == 0 || by_id.count(id) != 0) continue;
      std::vector<cv::Point2f> corners = fine.corners[k];
      // Pixel u of the original is centred at 2u + 0.5 in the upsampled image.
      for (cv::Point2f& c : corners) c = cv::Point2f((c.x - 0.5F) / 2.0F, (c.y - 0.5F) / 2.0F);
      detection.ids.push_back(id);
      detection.corners.push_back(std::move(corners));
    }
    by_id.clear();
    for (std::size_t k = 0; k < detection.ids.size(); ++k) by_id[detection.ids[k]].push_back(k);
  }
  const auto report = [&out](ProblemKind kind, int id, std::string detail) {
    out.problems.push_back(PerceptionProblem{kind, id, std::move(detail)});
  };

  // Table corners: check the calibration, measure this frame's homography.
  std::vector<cv::Point2d> table_image;
  std::vector<cv::Point2d> table_plane;
  double sum_squares = 0.0;
  for (int corner = 0; corner < 4; ++corner) {
    const int id = layout_.corner_ids[static_cast<std::size_t>(corner)];
    const auto found = by_id.find(id);
    if (found == by_id.end()) continue;
    if (found->second.size() > 1) {
      report(ProblemKind::kDuplicateMarker, id,
             "table corner marker " + std::to_string(id) + " seen " +
                 std::to_string(found->second.size()) + " times");
      continue;
    }
    const auto& detected = detection.corners[found->second.front()];
    const auto expected = camera::table_marker_corners(layout_, corner);
    for (std::size_t k = 0; k < 4; ++k) {
      const auto pixel = camera_.project(expected[k]);
      const Eigen::Vector2d measured(detected[k].x, detected[k].y);
      sum_squares += pixel ? (*pixel - measured).squaredNorm() : 1e12;
      table_image.emplace_back(detected[k].x, detected[k].y);
      table_plane.emplace_back(expected[k].x(), expected[k].y());
    }
  }
  if (table_image.empty()) {
    report(ProblemKind::kTableMarkersMissing, -1,
           "none of the table's corner markers is visible: the calibration cannot be checked");
  } else {
    out.table_reprojection_px = std::sqrt(sum_squares / static_cast<double>(table_image.size()));
    if (out.table_reprojection_px > config_.max_table_reprojection_px) {
      report(ProblemKind::kCameraMoved, -1,
             "table corner markers are " + format(out.table_reprojection_px, 2) +
                 " px (RMS) from where the calibration expects them (limit " +
                 format(config_.max_table_reprojection_px, 2) + " px): recalibrate");
    }
    if (table_image.size() >= 8) {
      const cv::Mat h = cv::findHomography(table_image, table_plane, 0);
      if (!h.empty()) {
        Eigen::Matrix3d homography;
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) homography(r, c) = h.at<double>(r, c);
        }
        out.image_to_table = homography;
      }
    }
  }

  struct Accepted {
    scene::SceneObject object;
    double confidence;
  };
  std::vector<Accepted> accepted;
  std::map<int, bool> accounted;  // registered id -> already reported or accepted
  const double half_x = layout_.table_size_x_m / 2.0 + config_.off_table_margin_m;
  const double half_y = layout_.table_size_y_m / 2.0 + config_.off_table_margin_m;
  for (const auto& [id, indices] : by_id) {
    if (std::find(layout_.corner_ids.begin(), layout_.corner_ids.end(), id) !=
        layout_.corner_ids.end()) {
      continue;
    }
    const auto spec_it = registry_.find(id);
    if (spec_it == registry_.end()) {
      report(ProblemKind::kUnknownMarker, id,
             "marker " + std::to_string(id) + " is not a registered object");
      continue;
    }
    const ObjectSpec& spec = spec_it->second;
    accounted[id] = true;
    if (indices.size() > 1) {
      report(ProblemKind::kDuplicateMarker, id,
             "object marker " + std::to_string(id) + " seen " + std::to_string(indices.size()) +
                 " times: none is used");
      continue;
    }
    const auto& pixels = detection.corners[indices.front()];
    std::array<Eigen::Vector2d, 4> on_face;
    bool cast_ok = true;
    for (std::size_t k = 0; k < 4; ++k) {
      const auto point =
          camera_.cast_to_plane(Eigen::Vector2d(pixels[k].x, pixels[k].y), spec.height);
      cast_ok = cast_ok && point.has_value();
      if (point) on_face[k] = point->head<2>();
    }
    double confidence = 0.0;
    if (cast_ok) {
      double side_min = 1e300;
      double side_max = 0.0;
      double side_sum = 0.0;
      for (std::size_t k = 0; k < 4; ++k) {
        const double side = (on_face[(k + 1) % 4] - on_face[k]).norm();
        side_min = std::min(side_min, side);
        side_max = std::max(side_max, side);
        side_sum += side;
      }
      const double diagonal_a = (on_face[2] - on_face[0]).norm();
      const double diagonal_b = (on_face[3] - on_face[1]).norm();
      const double error = (side_max - side_min) / (side_sum / 4.0) +
                           std::abs(diagonal_a - diagonal_b) / ((diagonal_a + diagonal_b) / 2.0);
      confidence = std::clamp(1.0 - error / kShapeErrorAtZeroConfidence, 0.0, 1.0);
    }
    if (confidence < config_.min_confidence) {
      report(ProblemKind::kLowConfidence, id,
             "object marker " + std::to_string(id) + " has confidence " + format(confidence, 2) +
                 " (minimum " + format(config_.min_confidence, 2) +
                 "): its shape is no square at the registered height");
      continue;
    }
    const Eigen::Vector2d centre = (on_face[0] + on_face[1] + on_face[2] + on_face[3]) / 4.0;
    // Marker +x runs corner 0 -> 1 (and 3 -> 2), marker +y runs 3 -> 0 (and 2 -> 1); the y axis
    // turned by -90 degrees is a second estimate of the x axis.
    const Eigen::Vector2d x_axis =
        ((on_face[1] - on_face[0]) + (on_face[2] - on_face[3])).normalized();
    const Eigen::Vector2d y_axis =
        ((on_face[0] - on_face[3]) + (on_face[1] - on_face[2])).normalized();
    const Eigen::Vector2d heading = x_axis + Eigen::Vector2d(y_axis.y(), -y_axis.x());
    const double yaw = std::atan2(heading.y(), heading.x());
    if (std::abs(centre.x()) > half_x || std::abs(centre.y()) > half_y) {
      report(ProblemKind::kOffTable, id,
             "object " + std::to_string(id) + " seen at (" + format(centre.x()) + ", " +
                 format(centre.y()) + ") m, off the table");
      continue;
    }
    const auto track = tracks_.find(id);
    if (track != tracks_.end()) {
      const double dt_s = static_cast<double>(frame.capture_ns - track->second.capture_ns) * 1e-9;
      const double moved = std::hypot(centre.x() - track->second.x, centre.y() - track->second.y);
      const double allowed = config_.max_speed_mps * std::max(dt_s, 0.0) + config_.position_noise_m;
      if (moved > allowed) {
        report(ProblemKind::kTooFast, id,
               "object " + std::to_string(id) + " moved " + format(moved * 1000.0, 1) + " mm in " +
                   format(dt_s * 1000.0, 1) + " ms (at most " + format(allowed * 1000.0, 1) +
                   " mm at " + format(config_.max_speed_mps, 2) + " m/s)");
        continue;
      }
    }
    tracks_[id] = Track{centre.x(), centre.y(), frame.capture_ns};
    scene::SceneObject object;
    object.shape = spec.shape;
    object.size_x = spec.size_x;
    object.size_y = spec.size_y;
    object.height = spec.height;
    object.x = centre.x();
    object.y = centre.y();
    object.z = spec.height / 2.0;
    object.yaw = yaw;
    object.is_target = spec.is_target;
    object.id = id;
    accepted.push_back(Accepted{object, confidence});
  }
  for (const auto& [id, spec] : registry_) {
    if (accounted.count(id) == 0) {
      report(ProblemKind::kLostObject, id,
             std::string(spec.is_target ? "target" : "object") + " " + std::to_string(id) +
                 " is not seen");
    }
  }
  std::stable_sort(accepted.begin(), accepted.end(), [](const Accepted& a, const Accepted& b) {
    if (a.object.is_target != b.object.is_target) return a.object.is_target;
    return a.object.id < b.object.id;
  });
  for (const Accepted& a : accepted) {
    out.scene.objects.push_back(a.object);
    out.confidence.push_back(a.confidence);
  }
  return out;
}

}  // namespace rhp::hal::perception
