#pragma once
// A task instance of the table task: object specifications (shape, size, mass, friction, initial
// pose), the target region and the initial gripper pose; lossless JSON. The simulation's own
// value types: an observed scene (rhp/scene/scene.h) carries no masses or frictions.
// Units: metres, radians, kilograms. Table frame (rhp/scene/frames.h).

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "rhp/scene/scene.h"

namespace rhp::sim {

using scene::ShapeKind;
using scene::to_string;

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
  static constexpr int kTargetIndex = scene::kTargetIndex;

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

}  // namespace rhp::sim
