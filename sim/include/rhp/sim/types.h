#pragma once
// Value types of the table task: object specifications, tasks and observed scene states.
// Units: metres, radians, kilograms, seconds. World frame: table centre at the origin, table top
// at z = 0, x right, y up (top view), yaw counter-clockwise about +z.

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

namespace rhp::sim {

enum class ShapeKind { kBox, kCylinder };

const char* to_string(ShapeKind kind);

/// One rigid object of a task, at its initial pose, resting on the table.
struct ObjectSpec {
  ShapeKind shape = ShapeKind::kBox;
  /// Box: side lengths along its local x and y. Cylinder: size_x = size_y = diameter.
  double size_x = 0.04;
  double size_y = 0.04;
  double height = 0.05;
  double mass_kg = 0.1;
  /// Coulomb friction coefficient of this object's surface (combined with the other surface's).
  double friction = 0.5;
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;

  /// Radius of the object's footprint's circumscribed circle.
  [[nodiscard]] double footprint_radius() const;
  bool operator==(const ObjectSpec& other) const;
};

/// A task instance: objects (objects[kTargetIndex] is the target), target region, initial gripper
/// pose. A small value type: it converts to and from JSON losslessly (numbers are written with
/// round-trip precision), so any task can be stored, reported and replayed exactly.
struct Task {
  static constexpr int kTargetIndex = 0;

  std::uint64_t seed = 0;
  int index = 0;
  std::vector<ObjectSpec> objects;
  double region_x = 0.0;
  double region_y = 0.0;
  double region_radius = 0.06;
  double gripper_x = 0.0;
  double gripper_y = 0.0;
  double gripper_yaw = 0.0;

  bool operator==(const Task& other) const;
};

void to_json(nlohmann::json& j, const ObjectSpec& spec);
void from_json(const nlohmann::json& j, ObjectSpec& spec);
void to_json(nlohmann::json& j, const Task& task);
void from_json(const nlohmann::json& j, Task& task);

/// Task to compact one-line JSON text, and back. `task_from_json_text` throws
/// std::invalid_argument naming the missing or malformed field.
std::string task_to_json_text(const Task& task);
Task task_from_json_text(const std::string& text);

/// The observable state of the scene: what perception produces and what a heuristic reads.
struct SceneObject {
  ShapeKind shape = ShapeKind::kBox;
  double size_x = 0.0;
  double size_y = 0.0;
  double height = 0.0;
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;  ///< height of the centre above the table top
  double yaw = 0.0;
  bool is_target = false;
  bool dropped = false;
};

struct GripperState {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
  /// Inner distance between the fingers (m).
  double jaw_gap = 0.0;
  bool jaw_closed = false;
  /// Index into SceneState::objects of the grasped object, or -1.
  int grasped = -1;
};

struct SceneState {
  double table_size_x = 0.6;
  double table_size_y = 0.6;
  double region_x = 0.0;
  double region_y = 0.0;
  double region_radius = 0.06;
  std::vector<SceneObject> objects;
  GripperState gripper;
  /// Gripper finger geometry, for rendering and heuristics (m).
  double finger_length = 0.02;
  double finger_width = 0.01;
  /// Inner gap of the open jaw: objects narrower than this can be grasped (m).
  double jaw_open_gap = 0.08;

  [[nodiscard]] const SceneObject& target() const { return objects[Task::kTargetIndex]; }
};

}  // namespace rhp::sim
