#pragma once
// Configuration of the simulated task: world physics, task distribution, reward, action spaces.
// The defaults in these structs are the embedded defaults; config/sim.yaml spells them out and
// `load_sim_config` overrides them from YAML, validating every value (rhp::config::Reader).

#include <string>

#include "rhp/config/gripper.h"
#include "rhp/config/reader.h"

namespace rhp::sim {

/// The simulated gripper. The jaw and finger geometry, speed and force limits are the cell's
/// gripper description (rhp::config::GripperSpec, `gripper:` in config/cell.yaml; see
/// gripper_from_spec): the same in the planner's model, in the executed world and on the arm. The
/// remaining fields are the simulation's own.
struct GripperConfig {
  double finger_length = 0.02;  ///< finger extent along the approach (local x) axis
  double finger_width = 0.012;  ///< finger thickness along the closing (local y) axis
  double finger_height = 0.06;
  double jaw_open_gap = 0.08;       ///< inner gap with the jaw open
  double jaw_closed_gap = 0.0;      ///< inner gap when closed on nothing
  double jaw_speed = 0.1;           ///< gap change rate while opening or closing (m/s)
  double grip_force = 10.0;         ///< each finger's squeezing force (N)
  double push_force = 8.0;          ///< planar force limit of the tool (N): a jammed push stalls
  double push_torque = 1.0;         ///< yaw torque limit of the tool (N m)
  double finger_clearance = 0.003;  ///< gap between finger bottoms and the table top
  double workspace_margin = 0.08;   ///< gripper may move this far beyond the table edges
  double palm_mass_kg = 0.5;        ///< the moving tool's mass (its dynamics under the force limit)
  double finger_mass_kg = 0.05;
};

/// The simulation's gripper with the cell's description applied (simulation-only fields kept).
GripperConfig gripper_from_spec(const config::GripperSpec& spec, GripperConfig base = {});

struct WorldConfig {
  double table_size_x = 0.6;
  double table_size_y = 0.6;
  double table_thickness = 0.05;
  double table_friction = 0.5;
  double gravity = 9.81;
  double step_s = 0.02;               ///< ODE step (dWorldStep): 3 mm of tool travel at full speed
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

/// Task distributions. `kHard` (the default) builds tasks on which clutter matters: a blocker on
/// the target's straight way to the region, surrounders close around the target, regions near an
/// edge with clutter towards that edge, targets too wide for the open jaw. `kSparse` is the first
/// generator's distribution (uniform, non-overlapping clutter), kept task-for-task identical.
enum class TaskProfile { kHard, kSparse };

const char* to_string(TaskProfile profile);
/// "hard" or "sparse"; throws std::invalid_argument naming the allowed values.
TaskProfile parse_task_profile(const std::string& text);

/// Distribution of generated tasks. Units: m, kg; probabilities in [0, 1]. The member defaults are
/// the hard profile's (task_profile_defaults(TaskProfile::kHard)). Fields marked (hard) are used
/// by the hard profile only; the sparse profile ignores them.
///
/// Hard profile, per task: the target, then clutter objects in this order of priority, as far as
/// the clutter count (uniform in [min_clutter, max_clutter]) allows:
///   1. the blocker (count >= 1);
///   2. the first surrounder (count >= 2);
///   3. in edge-region tasks, an edge object between the region and the region's edge (its
///      footprint 0 to 4 cm farther from that edge than clutter_edge_margin);
///   4. further surrounders, up to the task's surrounder count (in [min_surrounders,
///      max_surrounders]);
///   5. free clutter anywhere on the table.
/// So 0 clutter gives the target alone, 1 the blocker only, 2 the blocker and one surrounder.
/// The edge-region and push-only draws do not depend on the count; in an edge-region task the
/// blocker itself lies between the target and that edge (the target is farther from the edge than
/// the region by at least region_radius), so "clutter towards the edge" holds from 1 clutter on.
struct TaskConfig {
  TaskProfile profile = TaskProfile::kHard;
  int min_clutter = 2;         ///< clutter objects per task (besides the target), at least ...
  int max_clutter = 4;         ///< ... and at most (0..4)
  double box_side_min = 0.03;  ///< box side lengths (m)
  double box_side_max = 0.06;
  double cylinder_diameter_min = 0.03;  ///< cylinder diameters (m)
  double cylinder_diameter_max = 0.06;
  double height_min = 0.04;  ///< object heights (m)
  double height_max = 0.06;
  double mass_min_kg = 0.05;
  double mass_max_kg = 0.3;
  double friction_min = 0.3;  ///< Coulomb friction coefficients of the objects
  double friction_max = 0.7;
  double cylinder_probability = 0.4;  ///< probability that an object is a cylinder
  /// Sparse: every object centre at least this far from the table edges (m). Hard: the target's
  /// centre, the region centre and the initial gripper at least this far.
  double edge_margin = 0.07;
  double min_clearance = 0.01;  ///< minimum gap between any two objects (m, FCL distance)
  double region_radius = 0.05;  ///< target region disc radius (m); sparse 0.06
  double min_target_region_distance = 0.25;  ///< target centre to region centre, at least (m)
  double gripper_clearance = 0.03;  ///< initial gripper (open jaw) this far from objects (m)

  /// (hard) Clutter footprints at least this far from the table edges (m, measured to the
  /// footprint's bounding box, not its centre).
  double clutter_edge_margin = 0.035;
  /// (hard) The blocker's centre projects onto the target-to-region segment between these
  /// fractions of its length ...
  double blocker_min_fraction = 0.3;
  double blocker_max_fraction = 0.7;
  /// (hard) ... and lies at most this fraction of (target + blocker inscribed half-widths) off the
  /// segment's line, so a straight push of the target hits it whatever the orientations.
  double blocker_lateral_fraction = 0.8;
  /// (hard) Clutter beyond the blocker, the surrounders and the edge object also goes on the way,
  /// between these fractions of its length (the same lateral bound); anywhere on the table only
  /// if the way has no room left.
  double way_clutter_min_fraction = 0.15;
  double way_clutter_max_fraction = 0.85;
  /// (hard) The gripper starts with its centre at most this far from the target's (m).
  double gripper_start_max_distance = 0.25;
  /// (hard) The blocker's and the surrounders' mass: heavy enough that shoving them takes much of
  /// the tool's force (the cell's push_force), so going around them is often the better way (kg).
  double obstacle_mass_min_kg = 0.5;
  /// (hard) In edge tasks the way from the target to the region heads for the edge: within this
  /// angle of the edge's outward normal (rad), and the edge object lies near the way's
  /// continuation beyond the region.
  double edge_heading_max_angle = 0.7853981634;
  double obstacle_mass_max_kg = 1.4;
  int min_surrounders = 2;  ///< (hard) surrounders per task, at least (as far as the count allows)
  int max_surrounders = 2;  ///< (hard) ... and at most
  /// (hard) FCL gap between a surrounder and the target (m).
  double surrounder_gap_min = 0.01;
  double surrounder_gap_max = 0.025;
  /// (hard) Once the surrounders are placed (one or more), the open jaw moving straight in to be
  /// centred on a graspable target must sweep a finger through some clutter object from at least
  /// this fraction of approach directions (analyse_task's jaw_blocked_fraction).
  double min_jaw_blocked_fraction = 0.5;
  /// (hard) Probability that the region lies near an edge: region centre between
  /// region_edge_distance_min and region_edge_distance_max from one table edge (m); otherwise
  /// farther than region_edge_distance_max from every edge.
  double edge_region_probability = 0.5;
  double region_edge_distance_min = 0.08;
  double region_edge_distance_max = 0.13;
  /// (hard) Probability that the target is push-only: its narrowest footprint width exceeds the
  /// open jaw gap (world.gripper.jaw_open_gap) by at least push_only_margin (m), and its footprint
  /// is at most push_only_max_width (m) across. Other targets are graspable: narrowest width at
  /// most jaw_open_gap - grasp_margin (m).
  double push_only_probability = 0.33;
  double push_only_margin = 0.01;
  double push_only_max_width = 0.12;
  double grasp_margin = 0.01;
};

/// The defaults of a profile: kHard as the TaskConfig member defaults, kSparse as the first
/// generator's (0..4 clutter, 1.5 cm clearance, 0.15 m target-region distance).
TaskConfig task_profile_defaults(TaskProfile profile);

struct RewardConfig {
  double success = 1.0;
  double drop = -1.0;
  double per_action = -0.01;
  double discount = 0.95;
  int max_actions = 35;
};

struct ActionSpaceConfig {
  double discrete_step = 0.03;  ///< short translation primitives (m)
  /// Long translation primitives (m), the same 8 directions; 0: none (short ones only).
  double discrete_long_step = 0.1;
  double discrete_turn = 0.3926990817;  ///< rotation primitives: 22.5 degrees
  double continuous_max_translation = 0.15;
  double continuous_max_rotation = 0.7853981634;  ///< 45 degrees
};

/// How an episode's executed world relates to the planner's model (the `execution:` section).
/// kPerturbed (the default) is the robot's situation: the executed world's per-object masses and
/// frictions differ from the nominal ones the planner assumes, and the agent sees poses with noise.
/// kExact executes the planner's own model and shows the agent the exact state.
enum class ExecutionMode { kExact, kPerturbed };
const char* to_string(ExecutionMode mode);
/// "exact" or "perturbed"; throws std::invalid_argument otherwise.
ExecutionMode parse_execution_mode(const std::string& text);

struct ExecutionConfig {
  ExecutionMode mode = ExecutionMode::kPerturbed;
  /// Executed mass and friction of each object: nominal x U(1 - spread, 1 + spread).
  double mass_spread = 0.3;
  double friction_spread = 0.3;
  /// Observation noise: Gaussian, per planar axis (m) and on yaw (rad), standard deviations.
  double position_noise_m = 0.003;
  double yaw_noise_rad = 0.05;
};

struct SimConfig {
  WorldConfig world;
  TaskConfig task;
  RewardConfig reward;
  ActionSpaceConfig actions;
  ExecutionConfig execution;
};

/// Reads sections `world`, `task`, `reward`, `actions`, `execution` (all optional; absent keys keep
/// the defaults) and validates each value and cross-field constraint. Throws config::ConfigError.
SimConfig load_sim_config(const config::Reader& root);
SimConfig load_sim_config_file(const std::string& path);
/// Replaces the gripper description of `config` by the `gripper:` section of a cell file.
void apply_cell_gripper(SimConfig& config, const std::string& cell_path);
/// Re-checks cross-field constraints of a config built in code; throws std::invalid_argument.
void validate(const SimConfig& config);

}  // namespace rhp::sim
