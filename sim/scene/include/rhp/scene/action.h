#pragma once
// The action: one straight-line motion of the tool in the plane, then an optional jaw command.
//
// Two forms, one conversion (to_cell_action):
//  - ToolAction, as the planner and the heuristic choose it: relative, in the tool frame at the
//    start of the action (dx forward along the approach axis, dy to the left, dyaw counter-
//    clockwise). It does not depend on where the tool is, so it is what roll-outs sample and
//    what an action space holds.
//  - CellAction, as the arm executes it: the absolute target pose of the tool centre in the cell
//    frame (frames.h), reached along a straight line from the tool's pose at the start.
//
// Units: metres and radians.

#include <string>

#include "rhp/scene/frames.h"

namespace rhp::scene {

/// What the jaw does after the motion: keep its state, open fully, or close (on an object
/// between the fingers, or on nothing).
enum class JawCommand { kKeep, kOpen, kClose };
[[nodiscard]] const char* to_string(JawCommand jaw) noexcept;

struct ToolAction {
  double dx = 0.0;    ///< m, along the tool's approach axis at the start
  double dy = 0.0;    ///< m, to the tool's left
  double dyaw = 0.0;  ///< rad, counter-clockwise
  JawCommand jaw = JawCommand::kKeep;
  bool operator==(const ToolAction& other) const {
    return dx == other.dx && dy == other.dy && dyaw == other.dyaw && jaw == other.jaw;
  }
};
/// e.g. "move(dx=0.03 dy=-0.015 dyaw=0.393)+close".
[[nodiscard]] std::string to_string(const ToolAction& action);

struct CellAction {
  PlanarPose target;  ///< tool centre at the end of the motion, cell frame
  JawCommand jaw = JawCommand::kKeep;
};

/// The cell-frame form of `action` started with the tool at `tool_in_cell`: the target is
/// compose(tool_in_cell, (dx, dy, dyaw)). The only conversion between the two forms.
[[nodiscard]] CellAction to_cell_action(const PlanarPose& tool_in_cell,
                                        const ToolAction& action) noexcept;

}  // namespace rhp::scene
