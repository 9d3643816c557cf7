#pragma once
// Marker perception: from one camera frame to an observed scene and a list of problems.
//
// The table's corner markers check the calibration each frame (and give the frame's image ->
// table homography); each object carries an ArUco marker on its top face whose id is the
// object's identity. The marker's corners are cast onto the plane of the top face (z = the
// registered height) with the calibrated camera: the top face lies closer to the camera than
// the table, and casting onto the table plane instead would shift an object seen off the optical
// axis outwards by height / camera height of its distance from the axis (6 mm at 10 cm for a 6 cm
// object 1 m below the camera).
//
// Nothing doubtful is passed on silently: a detection that is implausible (off the table, moved
// faster than max_speed_mps since it was last accepted, badly shaped, a marker seen twice) is left
// out of the scene and reported; a registered object not seen is reported lost. trustworthy()
// says whether a consumer may act on the scene (the daemon holds when it may not).

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rhp/config/reader.h"
#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/frame.h"
#include "rhp/hal/perception/calibration.h"
#include "rhp/scene/scene.h"

namespace rhp::hal::perception {

/// What the cell laid out: the object a marker id stands for (perception measures only pose).
struct ObjectSpec {
  scene::ShapeKind shape = scene::ShapeKind::kBox;
  double size_x = 0.0;  ///< m; cylinder: diameter
  double size_y = 0.0;
  double height = 0.0;  ///< m; the marker lies on the top face at this height
  bool is_target = false;
};
/// Marker id -> object.
using ObjectRegistry = std::map<int, ObjectSpec>;
/// The registry of a scene's objects, keyed by SceneObject::id (the cell knows its layout).
[[nodiscard]] ObjectRegistry registry_from_scene(const scene::SceneState& scene);

struct PerceptionConfig {
  /// Fastest an object may move between accepted observations (m/s); the gripper pushes at
  /// 0.15 m/s, so a faster jump is a misdetection (or a hand in the cell).
  double max_speed_mps = 0.5;
  /// Position noise allowed on top of max_speed_mps * dt (m).
  double position_noise_m = 0.005;
  /// An object centre this far outside the table edges is implausible (m).
  double off_table_margin_m = 0.0;
  /// RMS distance (px) between the detected corner-marker corners and where the calibration puts
  /// them: above it the camera (or the table) has moved and the calibration no longer holds.
  double max_table_reprojection_px = 2.0;
  /// Objects whose marker confidence (see ObservedScene::confidence) is below this are refused.
  double min_confidence = 0.5;
};
/// Reads a `perception:` section (every key optional, ranges checked, unknown keys refused).
[[nodiscard]] PerceptionConfig read_perception_config(const config::Reader& section);
/// The `perception:` section of a file (config/camera.yaml); defaults if the file has none.
[[nodiscard]] PerceptionConfig load_perception_config(const std::string& path);

enum class ProblemKind {
  kLostObject,           ///< registered, not seen (occluded, out of view, marker unreadable)
  kDuplicateMarker,      ///< one id seen more than once: none of its detections is used
  kOffTable,             ///< detected centre outside the table
  kTooFast,              ///< moved faster than max_speed_mps since last accepted
  kLowConfidence,        ///< marker shape inconsistent with a square at the registered height
  kUnknownMarker,        ///< a marker id neither registered nor a table corner (not blocking)
  kTableMarkersMissing,  ///< no corner marker seen: the calibration cannot be checked
  kCameraMoved,          ///< corner markers away from where the calibration expects them
  kBadFrame,             ///< empty, or not the calibrated resolution: nothing was detected
};
[[nodiscard]] const char* to_string(ProblemKind kind);
/// Whether a problem of this kind makes the scene untrustworthy.
[[nodiscard]] bool is_blocking(ProblemKind kind);

struct PerceptionProblem {
  ProblemKind kind = ProblemKind::kLostObject;
  int marker_id = -1;  ///< the object's or corner's marker, -1 if none
  std::string detail;  ///< human-readable, with the numbers
};

struct ObservedScene {
  /// Accepted objects, the target first, then by marker id; id = marker id, z = height / 2.
  /// Table size from the marker layout; region and gripper are not observed (left default).
  scene::SceneState scene;
  std::int64_t capture_ns = 0;  ///< the frame's capture time (lockfree::Clock)
  std::uint64_t sequence = 0;   ///< the frame's sequence
  /// Per object of scene.objects: 1 for a marker that casts to a perfect square at the
  /// registered height, falling linearly to 0 as side lengths and diagonals disagree by 40%
  /// (relative spread of the sides plus relative difference of the diagonals).
  std::vector<double> confidence;
  std::vector<PerceptionProblem> problems;
  /// This frame's image -> table-plane homography from the corner markers seen (at least two).
  std::optional<Eigen::Matrix3d> image_to_table;
  /// RMS of the corner markers' corners against the calibration (px); -1 if none seen.
  double table_reprojection_px = -1.0;

  /// No blocking problem and the target seen.
  [[nodiscard]] bool trustworthy() const;
};

class MarkerPerception {
 public:
  /// Throws std::invalid_argument if a registered id is a corner marker's id or outside the
  /// dictionary.
  MarkerPerception(PerceptionConfig config, camera::TableMarkerLayout layout,
                   CameraCalibration calibration, ObjectRegistry registry);

  /// Detects and judges one frame. Stateful: remembers each object's last accepted pose and
  /// time for the speed check (frames must come in capture order).
  [[nodiscard]] ObservedScene observe(const camera::Frame& frame);
  /// Forgets the remembered poses (a new task, a new layout).
  void reset();
  /// Replaces the registry (the cell laid out new objects); also resets.
  void set_registry(ObjectRegistry registry);

 private:
  struct Track {
    double x = 0.0;
    double y = 0.0;
    std::int64_t capture_ns = 0;
  };
  PerceptionConfig config_;
  camera::TableMarkerLayout layout_;
  CameraCalibration calibration_;
  camera::PinholeCamera camera_;
  ObjectRegistry registry_;
  std::map<int, Track> tracks_;
  int dictionary_id_ = 0;
};

/// The ArUco detector settings perception and calibration share (corner refinement on).
struct MarkerDetection {
  std::vector<int> ids;
  std::vector<std::vector<cv::Point2f>> corners;  ///< per marker, ArUco corner order
};
[[nodiscard]] MarkerDetection detect_markers(const cv::Mat& image, int dictionary_id);

}  // namespace rhp::hal::perception
