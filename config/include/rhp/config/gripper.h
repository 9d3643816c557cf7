#pragma once
// The cell's parallel-jaw gripper: one description read by the simulation (the planner's model and
// the executed world) and by the arm (its gripper joint's open and closed positions). It lives in
// the `gripper:` section of the cell file (config/cell.yaml); the defaults below are that file's
// values, and a test keeps the two equal.
//
// Frame: the tool frame of the arm, x along the approach axis, y along the closing axis, z up.
// Units: metres, metres per second, newtons, newton metres.

#include <string>

#include "rhp/config/reader.h"

namespace rhp::config {

struct GripperSpec {
  double jaw_open_m = 0.08;       ///< inner gap between the fingers when open
  double jaw_closed_m = 0.0;      ///< inner gap when closed on nothing
  double jaw_speed_mps = 0.1;     ///< rate of change of the gap while opening or closing
  double finger_length_m = 0.02;  ///< finger extent along the approach (x) axis
  double finger_width_m = 0.012;  ///< finger thickness along the closing (y) axis
  double finger_height_m = 0.06;  ///< finger extent down from the tool flange
  double grip_force_n = 10.0;     ///< squeezing force of each finger while closing or holding
  double push_force_n = 8.0;      ///< largest planar force the tool exerts (the arm's limit)
  double push_torque_nm = 1.0;    ///< largest torque about the vertical axis

  bool operator==(const GripperSpec& other) const;
  bool operator!=(const GripperSpec& other) const { return !(*this == other); }
};

/// Reads a `gripper:` section (every key required: this is the cell's one description) and checks
/// each value and the cross-field constraints. Throws ConfigError naming key, value and range.
[[nodiscard]] GripperSpec read_gripper_spec(const Reader& gripper_section);
/// The `gripper:` section of a cell file.
[[nodiscard]] GripperSpec load_gripper_spec(const std::string& cell_path);

}  // namespace rhp::config
