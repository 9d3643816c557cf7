#pragma once
// The observed scene: what perception (or the simulation, or the virtual cell) reports and what
// the planner, the heuristic and the executive read. Planar poses in the table frame (frames.h);
// units metres and radians. No masses or frictions: those are not observable (the planner adds
// its priors, sim/real_to_sim.h).

#include <cstdint>
#include <vector>

namespace rhp::scene {

enum class ShapeKind { kBox, kCylinder };
[[nodiscard]] const char* to_string(ShapeKind kind);

/// Index of the target in SceneState::objects (and in a task's objects).
inline constexpr int kTargetIndex = 0;

struct SceneObject {
  ShapeKind shape = ShapeKind::kBox;
  /// Box: side lengths along its local x and y. Cylinder: size_x = size_y = diameter.
  double size_x = 0.0;
  double size_y = 0.0;
  double height = 0.0;
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;  ///< height of the centre above the table top (upright at rest: height / 2)
  double yaw = 0.0;
  bool is_target = false;
  /// The observer already judged it off the table (e.g. the simulation saw it fall); the
  /// judgement (judgement.h) also decides from the pose.
  bool dropped = false;
  /// Stable identity across observations of one task: perception's marker id, the simulation's
  /// index in the task. Objects keep their order in `objects`; `id` lets a consumer check that
  /// two scenes hold the same objects.
  std::int32_t id = -1;
};

struct GripperState {
  double x = 0.0;  ///< tool centre, table frame
  double y = 0.0;
  double yaw = 0.0;  ///< approach axis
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

  /// objects[kTargetIndex]; the scene must hold at least one object.
  [[nodiscard]] const SceneObject& target() const { return objects[kTargetIndex]; }
};

/// True if `a` and `b` hold the same objects: the same count and, in order, the same id and
/// shape (poses may differ).
[[nodiscard]] bool same_objects(const SceneState& a, const SceneState& b) noexcept;

}  // namespace rhp::scene
