#pragma once
// The frames of the cell, and the one place poses are moved between them.
//
//  - Table frame: origin at the centre of the table top, z up, x right and y up in the top view,
//    yaw counter-clockwise about +z. The simulation's world frame and the frame of every
//    SceneState (objects, tool, target region).
//  - Cell frame: the arm's frame (hal/arm: the arm base, its workspace and its kinematics are
//    given in it). The table lies in it at TablePlacement::table_in_cell; in the shipped cell
//    the two coincide (identity placement).
//  - Tool frame: at the tool centre (between the fingers), x along the jaw's approach axis, y to
//    its left, z up. An action is planned in the tool frame at the start of the action
//    (action.h).
//
// Units: metres and radians. Yaw is never wrapped by these functions: a turn of +3 rad stays +3
// rad, so a caller that needs the direction of a turn still has it.

namespace rhp::scene {

/// A pose in the plane: position of a frame's origin and the angle of its x axis, in some parent
/// frame (the name of a variable says which: `tool_in_cell`, `table_in_cell`).
struct PlanarPose {
  double x = 0.0;    ///< m
  double y = 0.0;    ///< m
  double yaw = 0.0;  ///< rad
  bool operator==(const PlanarPose& other) const {
    return x == other.x && y == other.y && yaw == other.yaw;
  }
};

/// `local` (a pose given in the frame `frame`) expressed in frame's parent:
///   x = frame.x + cos(frame.yaw) local.x - sin(frame.yaw) local.y, likewise y,
///   yaw = frame.yaw + local.yaw.
[[nodiscard]] PlanarPose compose(const PlanarPose& frame, const PlanarPose& local) noexcept;
/// The inverse of compose: `global` (given in frame's parent) expressed in `frame`.
[[nodiscard]] PlanarPose relative(const PlanarPose& frame, const PlanarPose& global) noexcept;

/// Where the table lies in the cell.
struct TablePlacement {
  PlanarPose table_in_cell;

  [[nodiscard]] PlanarPose to_cell(const PlanarPose& in_table) const noexcept {
    return compose(table_in_cell, in_table);
  }
  [[nodiscard]] PlanarPose to_table(const PlanarPose& in_cell) const noexcept {
    return relative(table_in_cell, in_cell);
  }
};

/// Angle wrapped to (-pi, pi].
[[nodiscard]] double wrap_angle(double angle) noexcept;

}  // namespace rhp::scene
