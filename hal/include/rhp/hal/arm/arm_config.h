#pragma once
// The `arm:` section of the cell description (config/cell.yaml), parsed into plain structs.
//
//   arm:
//     kinematics: {link1_m, link2_m, base_x_m, base_y_m, base_yaw_rad, elbow: positive|negative,
//                  reach_min_m, reach_max_m}
//     workspace:  {x_m: [min, max], y_m: [min, max]}      # cell frame, tool centre
//     joints:                                             # all five, units rad (rotary) or m
//       shoulder: {min, max, max_vel, max_acc, counts_per_unit, offset_counts, home}
//       elbow: ..., wrist: ..., lift: ..., gripper: ...
//     motion:     {max_speed_mps, max_accel_mps2, max_yaw_rate_radps, max_yaw_accel_radps2,
//                  max_time_scale, work_height_m}
//     control:    {rate_hz, bus_load_limit}
//     rt:         {policy: enforce|warn|off, lock_memory, fifo_priority, cpu, prefault_stack_kib}
//
// The jaw's open and closed gaps come from the cell's `gripper:` section
// (rhp::config::GripperSpec), the one gripper description shared with the simulation.
//
// The `rt:` mapping is accepted here but parsed by rt::read_rt_settings() (hal does not depend on
// rt). Every value is range-checked and unknown keys are refused (config::Reader contract);
// cross-key rules (min < max, reach within the links, home within limits, ...) throw ConfigError
// naming the keys and values.

#include <string>

#include "rhp/config/gripper.h"
#include "rhp/config/reader.h"
#include "rhp/hal/arm/arm_model.h"
#include "rhp/hal/arm/trajectory.h"

namespace rhp::hal::arm {

struct ControlSettings {
  double rate_hz = 250.0;       ///< [1, 1000]
  double bus_load_limit = 0.6;  ///< largest share of the bus the cycle traffic may take
};

struct ArmConfig {
  ArmModel model;
  MotionConfig motion;
  ControlSettings control;
};

/// Parses the `arm:` mapping with the cell's gripper description. Throws config::ConfigError.
[[nodiscard]] ArmConfig read_arm_config(const config::Reader& arm_section,
                                        const config::GripperSpec& gripper);
/// Loads `path` and parses its `arm:` and `gripper:` sections (the other top-level sections are
/// left to their owners).
[[nodiscard]] ArmConfig load_arm_config(const std::string& path);

}  // namespace rhp::hal::arm
