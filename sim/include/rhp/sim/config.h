#pragma once
// Configuration of the simulated task: world physics, task distribution, reward, action spaces.
// The defaults in these structs are the embedded defaults; config/sim.yaml spells them out and
// `load_sim_config` overrides them from YAML, validating every value (rhp::config::Reader).

#include <string>

#include "rhp/config/reader.h"

namespace rhp::sim {

struct GripperConfig {
  double finger_length = 0.02;  ///< finger extent along the approach (local x) axis
  double finger_width = 0.012;  ///< finger thickness along the closing (local y) axis
  double finger_height = 0.06;
  double finger_clearance = 0.003;  ///< gap between finger bottoms and the table top
  double jaw_open_gap = 0.11;       ///< inner gap with the jaw open
  double jaw_closed_gap = 0.004;    ///< inner gap when closed on nothing
  double jaw_speed = 0.25;          ///< finger closing speed (m/s, gap change rate)
  double grasp_lift = 0.004;        ///< a grasped object is lifted this much off the table
  double workspace_margin = 0.08;   ///< gripper may move this far beyond the table edges
};

struct WorldConfig {
  double table_size_x = 0.6;
  double table_size_y = 0.6;
  double table_thickness = 0.05;
  double table_friction = 0.5;
  double gravity = 9.81;
  double step_s = 0.01;               ///< ODE step (dWorldStep)
  double max_linear_speed = 0.15;     ///< gripper speed along a straight-line action (m/s)
  double max_angular_speed = 1.5;     ///< gripper yaw rate (rad/s)
  double settle_min_s = 0.04;         ///< always simulate at least this long after the motion
  double settle_max_s = 0.25;         ///< ... and at most this long
  double settle_linear_speed = 0.01;  ///< settled when every object is slower than this (m/s)
  double settle_angular_speed = 0.2;  ///< ... and rotates slower than this (rad/s)
  int max_contacts = 4;               ///< contact points per geom pair
  double contact_erp = 0.3;
  double contact_cfm = 1e-4;
  double drop_depth = 0.02;  ///< an object whose centre falls this far below its rest height drops
  GripperConfig gripper;
};

struct TaskConfig {
  int min_clutter = 0;
  int max_clutter = 4;
  double box_side_min = 0.03;
  double box_side_max = 0.06;
  double cylinder_diameter_min = 0.03;
  double cylinder_diameter_max = 0.06;
  double height_min = 0.04;
  double height_max = 0.06;
  double mass_min_kg = 0.05;
  double mass_max_kg = 0.3;
  double friction_min = 0.3;
  double friction_max = 0.7;
  double cylinder_probability = 0.4;
  double edge_margin = 0.07;     ///< objects are placed at least this far from the table edges
  double min_clearance = 0.015;  ///< minimum gap between placed objects (checked with FCL)
  double region_radius = 0.06;
  double min_target_region_distance = 0.15;
  double gripper_clearance = 0.03;  ///< initial gripper at least this far from every object
};

struct RewardConfig {
  double success = 1.0;
  double drop = -1.0;
  double per_action = -0.01;
  double discount = 0.95;
  int max_actions = 35;
};

struct ActionSpaceConfig {
  double discrete_step = 0.05;          ///< translation primitives (m)
  double discrete_turn = 0.3926990817;  ///< rotation primitives: 22.5 degrees
  double continuous_max_translation = 0.15;
  double continuous_max_rotation = 0.7853981634;  ///< 45 degrees
};

struct SimConfig {
  WorldConfig world;
  TaskConfig task;
  RewardConfig reward;
  ActionSpaceConfig actions;
};

/// Reads sections `world`, `task`, `reward`, `actions` (all optional; absent keys keep the
/// defaults) and validates each value and cross-field constraint. Throws config::ConfigError.
SimConfig load_sim_config(const config::Reader& root);
SimConfig load_sim_config_file(const std::string& path);
/// Re-checks cross-field constraints of a config built in code; throws std::invalid_argument.
void validate(const SimConfig& config);

}  // namespace rhp::sim
