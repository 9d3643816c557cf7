#include "rhp/sim/config.h"

#include <cmath>
#include <stdexcept>

namespace rhp::sim {
namespace {

GripperConfig load_gripper(const config::Reader& r, const GripperConfig& d) {
  // The jaw and fingers are the cell's gripper description: refuse them here with a pointer there.
  for (const char* moved : {"finger_length", "finger_width", "finger_height", "jaw_open_gap",
                            "jaw_closed_gap", "jaw_speed", "grasp_lift"}) {
    if (r.has(moved))
      throw r.error(moved,
                    "the gripper's geometry, speed and forces are the cell's gripper description "
                    "(the `gripper:` section of config/cell.yaml), not a simulation setting");
  }
  r.reject_unknown_keys({"finger_clearance", "workspace_margin", "palm_mass_kg", "finger_mass_kg"});
  GripperConfig g = d;
  g.finger_clearance = r.number("finger_clearance", d.finger_clearance, 0.0, 0.02);
  g.workspace_margin = r.number("workspace_margin", d.workspace_margin, 0.0, 0.5);
  g.palm_mass_kg = r.number("palm_mass_kg", d.palm_mass_kg, 0.01, 20.0);
  g.finger_mass_kg = r.number("finger_mass_kg", d.finger_mass_kg, 0.001, 5.0);
  return g;
}

WorldConfig load_world(const config::Reader& r) {
  r.reject_unknown_keys({"table_size_x", "table_size_y", "table_thickness", "table_friction",
                         "gravity", "step_s", "max_linear_speed", "max_angular_speed",
                         "settle_min_s", "settle_max_s", "settle_linear_speed",
                         "settle_angular_speed", "max_contacts", "contact_erp", "contact_cfm",
                         "drop_depth", "gripper"});
  const WorldConfig d;
  WorldConfig w;
  w.table_size_x = r.number("table_size_x", d.table_size_x, 0.2, 2.0);
  w.table_size_y = r.number("table_size_y", d.table_size_y, 0.2, 2.0);
  w.table_thickness = r.number("table_thickness", d.table_thickness, 0.01, 0.5);
  w.table_friction = r.number("table_friction", d.table_friction, 0.0, 2.0);
  w.gravity = r.number("gravity", d.gravity, 0.0, 20.0);
  w.step_s = r.number("step_s", d.step_s, 0.0005, 0.02);
  w.max_linear_speed = r.number("max_linear_speed", d.max_linear_speed, 0.01, 1.0);
  w.max_angular_speed = r.number("max_angular_speed", d.max_angular_speed, 0.1, 10.0);
  w.settle_min_s = r.number("settle_min_s", d.settle_min_s, 0.0, 2.0);
  w.settle_max_s = r.number("settle_max_s", d.settle_max_s, 0.0, 5.0);
  w.settle_linear_speed = r.number("settle_linear_speed", d.settle_linear_speed, 1e-5, 1.0);
  w.settle_angular_speed = r.number("settle_angular_speed", d.settle_angular_speed, 1e-4, 10.0);
  w.max_contacts = r.integer("max_contacts", d.max_contacts, 1, 8);
  w.contact_erp = r.number("contact_erp", d.contact_erp, 0.01, 1.0);
  w.contact_cfm = r.number("contact_cfm", d.contact_cfm, 0.0, 0.1);
  w.drop_depth = r.number("drop_depth", d.drop_depth, 0.001, 0.5);
  w.gripper = load_gripper(r.optional_section("gripper"), d.gripper);
  if (w.settle_max_s < w.settle_min_s)
    throw r.error("settle_max_s", "value " + std::to_string(w.settle_max_s) +
                                      " must be >= settle_min_s (" +
                                      std::to_string(w.settle_min_s) + ")");
  return w;
}

TaskConfig load_task(const config::Reader& r, const WorldConfig& world) {
  r.reject_unknown_keys({"profile",
                         "min_clutter",
                         "max_clutter",
                         "box_side_min",
                         "box_side_max",
                         "cylinder_diameter_min",
                         "cylinder_diameter_max",
                         "height_min",
                         "height_max",
                         "mass_min_kg",
                         "mass_max_kg",
                         "friction_min",
                         "friction_max",
                         "cylinder_probability",
                         "edge_margin",
                         "min_clearance",
                         "region_radius",
                         "min_target_region_distance",
                         "gripper_clearance",
                         "clutter_edge_margin",
                         "blocker_min_fraction",
                         "blocker_max_fraction",
                         "blocker_lateral_fraction",
                         "way_clutter_min_fraction",
                         "way_clutter_max_fraction",
                         "gripper_start_max_distance",
                         "obstacle_mass_min_kg",
                         "edge_heading_max_angle",
                         "obstacle_mass_max_kg",
                         "min_surrounders",
                         "max_surrounders",
                         "surrounder_gap_min",
                         "surrounder_gap_max",
                         "min_jaw_blocked_fraction",
                         "edge_region_probability",
                         "region_edge_distance_min",
                         "region_edge_distance_max",
                         "push_only_probability",
                         "push_only_margin",
                         "push_only_max_width",
                         "grasp_margin"});
  // The profile selects the defaults; every other key then overrides them.
  const TaskProfile profile =
      parse_task_profile(r.choice("profile", to_string(TaskProfile::kHard), {"hard", "sparse"}));
  const TaskConfig d = task_profile_defaults(profile);
  TaskConfig t;
  t.profile = profile;
  t.min_clutter = r.integer("min_clutter", d.min_clutter, 0, 4);
  t.max_clutter = r.integer("max_clutter", d.max_clutter, 0, 4);
  t.box_side_min = r.number("box_side_min", d.box_side_min, 0.01, 0.2);
  t.box_side_max = r.number("box_side_max", d.box_side_max, 0.01, 0.2);
  t.cylinder_diameter_min = r.number("cylinder_diameter_min", d.cylinder_diameter_min, 0.01, 0.2);
  t.cylinder_diameter_max = r.number("cylinder_diameter_max", d.cylinder_diameter_max, 0.01, 0.2);
  t.height_min = r.number("height_min", d.height_min, 0.01, 0.2);
  t.height_max = r.number("height_max", d.height_max, 0.01, 0.2);
  t.mass_min_kg = r.number("mass_min_kg", d.mass_min_kg, 0.005, 5.0);
  t.mass_max_kg = r.number("mass_max_kg", d.mass_max_kg, 0.005, 5.0);
  t.friction_min = r.number("friction_min", d.friction_min, 0.05, 2.0);
  t.friction_max = r.number("friction_max", d.friction_max, 0.05, 2.0);
  t.cylinder_probability = r.number("cylinder_probability", d.cylinder_probability, 0.0, 1.0);
  t.edge_margin = r.number("edge_margin", d.edge_margin, 0.0, 0.5);
  t.min_clearance = r.number("min_clearance", d.min_clearance, 0.0, 0.2);
  t.region_radius = r.number("region_radius", d.region_radius, 0.01, 0.3);
  t.min_target_region_distance =
      r.number("min_target_region_distance", d.min_target_region_distance, 0.0, 1.0);
  t.gripper_clearance = r.number("gripper_clearance", d.gripper_clearance, 0.0, 0.5);
  t.clutter_edge_margin = r.number("clutter_edge_margin", d.clutter_edge_margin, 0.0, 0.5);
  t.blocker_min_fraction = r.number("blocker_min_fraction", d.blocker_min_fraction, 0.05, 0.95);
  t.blocker_max_fraction = r.number("blocker_max_fraction", d.blocker_max_fraction, 0.05, 0.95);
  t.blocker_lateral_fraction =
      r.number("blocker_lateral_fraction", d.blocker_lateral_fraction, 0.0, 0.95);
  t.way_clutter_min_fraction =
      r.number("way_clutter_min_fraction", d.way_clutter_min_fraction, 0.05, 0.95);
  t.way_clutter_max_fraction =
      r.number("way_clutter_max_fraction", d.way_clutter_max_fraction, 0.05, 0.95);
  t.gripper_start_max_distance =
      r.number("gripper_start_max_distance", d.gripper_start_max_distance, 0.1, 2.0);
  t.edge_heading_max_angle =
      r.number("edge_heading_max_angle", d.edge_heading_max_angle, 0.1, M_PI / 2.0);
  t.obstacle_mass_min_kg = r.number("obstacle_mass_min_kg", d.obstacle_mass_min_kg, 0.005, 5.0);
  t.obstacle_mass_max_kg = r.number("obstacle_mass_max_kg", d.obstacle_mass_max_kg, 0.005, 5.0);
  t.min_surrounders = r.integer("min_surrounders", d.min_surrounders, 0, 3);
  t.max_surrounders = r.integer("max_surrounders", d.max_surrounders, 0, 3);
  t.surrounder_gap_min = r.number("surrounder_gap_min", d.surrounder_gap_min, 0.0, 0.2);
  t.surrounder_gap_max = r.number("surrounder_gap_max", d.surrounder_gap_max, 0.0, 0.2);
  t.min_jaw_blocked_fraction =
      r.number("min_jaw_blocked_fraction", d.min_jaw_blocked_fraction, 0.0, 0.9);
  t.edge_region_probability =
      r.number("edge_region_probability", d.edge_region_probability, 0.0, 1.0);
  t.region_edge_distance_min =
      r.number("region_edge_distance_min", d.region_edge_distance_min, 0.0, 0.5);
  t.region_edge_distance_max =
      r.number("region_edge_distance_max", d.region_edge_distance_max, 0.0, 0.5);
  t.push_only_probability = r.number("push_only_probability", d.push_only_probability, 0.0, 1.0);
  t.push_only_margin = r.number("push_only_margin", d.push_only_margin, 0.0, 0.1);
  t.push_only_max_width = r.number("push_only_max_width", d.push_only_max_width, 0.02, 0.3);
  t.grasp_margin = r.number("grasp_margin", d.grasp_margin, 0.0, 0.1);
  auto ordered = [&](const char* lo_key, double lo, const char* hi_key, double hi) {
    if (lo > hi)
      throw r.error(hi_key, "value " + std::to_string(hi) + " must be >= " + lo_key + " (" +
                                std::to_string(lo) + ")");
  };
  ordered("min_clutter", t.min_clutter, "max_clutter", t.max_clutter);
  ordered("box_side_min", t.box_side_min, "box_side_max", t.box_side_max);
  ordered("cylinder_diameter_min", t.cylinder_diameter_min, "cylinder_diameter_max",
          t.cylinder_diameter_max);
  ordered("height_min", t.height_min, "height_max", t.height_max);
  ordered("mass_min_kg", t.mass_min_kg, "mass_max_kg", t.mass_max_kg);
  ordered("obstacle_mass_min_kg", t.obstacle_mass_min_kg, "obstacle_mass_max_kg",
          t.obstacle_mass_max_kg);
  ordered("friction_min", t.friction_min, "friction_max", t.friction_max);
  ordered("blocker_min_fraction", t.blocker_min_fraction, "blocker_max_fraction",
          t.blocker_max_fraction);
  ordered("way_clutter_min_fraction", t.way_clutter_min_fraction, "way_clutter_max_fraction",
          t.way_clutter_max_fraction);
  ordered("min_surrounders", t.min_surrounders, "max_surrounders", t.max_surrounders);
  ordered("surrounder_gap_min", t.surrounder_gap_min, "surrounder_gap_max", t.surrounder_gap_max);
  ordered("region_edge_distance_min", t.region_edge_distance_min, "region_edge_distance_max",
          t.region_edge_distance_max);
  const double usable = std::min(world.table_size_x, world.table_size_y) / 2.0 - t.edge_margin;
  if (usable < 0.05)
    throw r.error("edge_margin", "value " + std::to_string(t.edge_margin) +
                                     " leaves no room on a table of " +
                                     std::to_string(world.table_size_x) + " x " +
                                     std::to_string(world.table_size_y) + " m");
  if (t.profile == TaskProfile::kHard) {
    // The rest depends on the gripper too, which a cell file may still replace: the generator
    // re-checks everything (check_task_config) when it is built.
    if (t.surrounder_gap_min < t.min_clearance)
      throw r.error("surrounder_gap_min", "value " + std::to_string(t.surrounder_gap_min) +
                                              " must be >= min_clearance (" +
                                              std::to_string(t.min_clearance) + ")");
    const double half_min = std::min(world.table_size_x, world.table_size_y) / 2.0;
    if (t.region_edge_distance_max >= half_min - t.region_radius)
      throw r.error("region_edge_distance_max",
                    "value " + std::to_string(t.region_edge_distance_max) +
                        " leaves no room for a region away from the edges of a table of " +
                        std::to_string(world.table_size_x) + " x " +
                        std::to_string(world.table_size_y) + " m");
  }
  return t;
}

RewardConfig load_reward(const config::Reader& r) {
  r.reject_unknown_keys({"success", "drop", "per_action", "discount", "max_actions"});
  const RewardConfig d;
  RewardConfig out;
  out.success = r.number("success", d.success, 0.0, 100.0);
  out.drop = r.number("drop", d.drop, -100.0, 0.0);
  out.per_action = r.number("per_action", d.per_action, -10.0, 0.0);
  out.discount = r.number("discount", d.discount, 0.0, 1.0);
  out.max_actions = r.integer("max_actions", d.max_actions, 1, 1000);
  return out;
}

ActionSpaceConfig load_actions(const config::Reader& r) {
  r.reject_unknown_keys({"discrete_step", "discrete_long_step", "discrete_turn",
                         "continuous_max_translation", "continuous_max_rotation"});
  const ActionSpaceConfig d;
  ActionSpaceConfig a;
  a.discrete_step = r.number("discrete_step", d.discrete_step, 0.005, 0.3);
  a.discrete_long_step = r.number("discrete_long_step", d.discrete_long_step, 0.0, 0.3);
  if (a.discrete_long_step > 0.0 && a.discrete_long_step <= a.discrete_step)
    throw r.error("discrete_long_step", "value " + std::to_string(a.discrete_long_step) +
                                            " must be 0 (none) or > discrete_step (" +
                                            std::to_string(a.discrete_step) + ")");
  a.discrete_turn = r.number("discrete_turn", d.discrete_turn, 0.01, M_PI);
  a.continuous_max_translation =
      r.number("continuous_max_translation", d.continuous_max_translation, 0.005, 0.5);
  a.continuous_max_rotation =
      r.number("continuous_max_rotation", d.continuous_max_rotation, 0.01, M_PI);
  return a;
}

ExecutionConfig load_execution(const config::Reader& r) {
  r.reject_unknown_keys(
      {"mode", "mass_spread", "friction_spread", "position_noise_m", "yaw_noise_rad"});
  const ExecutionConfig d;
  ExecutionConfig e;
  e.mode = parse_execution_mode(r.choice("mode", to_string(d.mode), {"exact", "perturbed"}));
  e.mass_spread = r.number("mass_spread", d.mass_spread, 0.0, 0.9);
  e.friction_spread = r.number("friction_spread", d.friction_spread, 0.0, 0.9);
  e.position_noise_m = r.number("position_noise_m", d.position_noise_m, 0.0, 0.05);
  e.yaw_noise_rad = r.number("yaw_noise_rad", d.yaw_noise_rad, 0.0, 1.0);
  return e;
}

}  // namespace

const char* to_string(TaskProfile profile) {
  return profile == TaskProfile::kSparse ? "sparse" : "hard";
}

TaskProfile parse_task_profile(const std::string& text) {
  if (text == "hard") return TaskProfile::kHard;
  if (text == "sparse") return TaskProfile::kSparse;
  throw std::invalid_argument("unknown task profile '" + text + "' (allowed: hard, sparse)");
}

TaskConfig task_profile_defaults(TaskProfile profile) {
  TaskConfig t;
  t.profile = profile;
  if (profile == TaskProfile::kSparse) {
    // The first generator's distribution; its hard-only fields keep their values, unused.
    t.min_clutter = 0;
    t.max_clutter = 4;
    t.min_clearance = 0.015;
    t.min_target_region_distance = 0.15;
    t.region_radius = 0.06;
  }
  return t;
}

const char* to_string(ExecutionMode mode) {
  return mode == ExecutionMode::kExact ? "exact" : "perturbed";
}

ExecutionMode parse_execution_mode(const std::string& text) {
  if (text == "exact") return ExecutionMode::kExact;
  if (text == "perturbed") return ExecutionMode::kPerturbed;
  throw std::invalid_argument("unknown execution mode '" + text + "' (allowed: exact, perturbed)");
}

SimConfig load_sim_config(const config::Reader& root) {
  root.reject_unknown_keys({"world", "task", "reward", "actions", "execution"});
  SimConfig c;
  c.world = load_world(root.optional_section("world"));
  c.task = load_task(root.optional_section("task"), c.world);
  c.reward = load_reward(root.optional_section("reward"));
  c.actions = load_actions(root.optional_section("actions"));
  c.execution = load_execution(root.optional_section("execution"));
  return c;
}

SimConfig load_sim_config_file(const std::string& path) {
  return load_sim_config(config::Reader::load_file(path));
}

GripperConfig gripper_from_spec(const config::GripperSpec& spec, GripperConfig base) {
  base.finger_length = spec.finger_length_m;
  base.finger_width = spec.finger_width_m;
  base.finger_height = spec.finger_height_m;
  base.jaw_open_gap = spec.jaw_open_m;
  base.jaw_closed_gap = spec.jaw_closed_m;
  base.jaw_speed = spec.jaw_speed_mps;
  base.grip_force = spec.grip_force_n;
  base.push_force = spec.push_force_n;
  base.push_torque = spec.push_torque_nm;
  return base;
}

void apply_cell_gripper(SimConfig& config, const std::string& cell_path) {
  config.world.gripper =
      gripper_from_spec(config::load_gripper_spec(cell_path), config.world.gripper);
}

void validate(const SimConfig& c) {
  if (c.world.step_s <= 0.0) throw std::invalid_argument("world.step_s must be > 0");
  if (c.world.max_linear_speed <= 0.0)
    throw std::invalid_argument("world.max_linear_speed must be > 0");
  if (c.task.max_clutter < c.task.min_clutter || c.task.max_clutter > 4)
    throw std::invalid_argument("task.max_clutter must be in [min_clutter, 4]");
  if (c.reward.max_actions < 1) throw std::invalid_argument("reward.max_actions must be >= 1");
}

}  // namespace rhp::sim
