#include "rhp/hal/arm/arm_config.h"

#include <cmath>
#include <cstdio>

namespace rhp::hal::arm {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string num(double v) {
  char text[64];
  std::snprintf(text, sizeof(text), "%g", v);
  return text;
}

struct JointUnits {
  double pos_min;
  double pos_max;
  double vel_max;
  double acc_max;
};

JointLimits read_joint(const config::Reader& j, const JointUnits& units, EncoderScale& encoder,
                       double& home) {
  j.reject_unknown_keys(
      {"min", "max", "max_vel", "max_acc", "counts_per_unit", "offset_counts", "home"});
  JointLimits l;
  l.min = j.required_number("min", units.pos_min, units.pos_max);
  l.max = j.required_number("max", units.pos_min, units.pos_max);
  if (!(l.min < l.max)) {
    throw j.error("max", "must be greater than min (" + num(l.min) + "), got " + num(l.max));
  }
  l.max_vel = j.required_number("max_vel", 1e-6, units.vel_max);
  l.max_acc = j.required_number("max_acc", 1e-6, units.acc_max);
  encoder.counts_per_unit = j.required_number("counts_per_unit", -1e12, 1e12);
  if (std::fabs(encoder.counts_per_unit) < 1e-9) {
    throw j.error("counts_per_unit", "must be non-zero, got " + num(encoder.counts_per_unit));
  }
  encoder.offset_counts = j.number("offset_counts", 0.0, -2147483648.0, 2147483647.0);
  home = j.required_number("home", l.min, l.max);
  // Drive positions are int32 counts: the whole joint range must be representable.
  for (double p : {l.min, l.max}) {
    const double counts = encoder.offset_counts + p * encoder.counts_per_unit;
    if (counts < -2147483648.0 || counts > 2147483647.0) {
      throw j.error("counts_per_unit",
                    "joint limit " + num(p) + " maps to " + num(counts) + " counts, outside int32");
    }
  }
  return l;
}

}  // namespace

ArmConfig read_arm_config(const config::Reader& arm, const config::GripperSpec& gripper) {
  arm.reject_unknown_keys({"kinematics", "workspace", "joints", "motion", "control", "rt"});
  ArmConfig cfg;

  const config::Reader k = arm.section("kinematics");
  k.reject_unknown_keys({"link1_m", "link2_m", "base_x_m", "base_y_m", "base_yaw_rad", "elbow",
                         "reach_min_m", "reach_max_m"});
  ArmGeometry g;
  g.link1 = k.required_number("link1_m", 0.01, 5.0);
  g.link2 = k.required_number("link2_m", 0.01, 5.0);
  g.base_x = k.required_number("base_x_m", -10.0, 10.0);
  g.base_y = k.required_number("base_y_m", -10.0, 10.0);
  g.base_yaw = k.number("base_yaw_rad", 0.0, -kPi, kPi);
  g.elbow = k.choice("elbow", "positive", {"positive", "negative"}) == "negative"
                ? ElbowBranch::kNegative
                : ElbowBranch::kPositive;
  const double inner = std::fabs(g.link1 - g.link2);
  const double outer = g.link1 + g.link2;
  g.reach_min = k.required_number("reach_min_m", 0.0, outer);
  g.reach_max = k.required_number("reach_max_m", 0.0, outer);
  if (g.reach_min < inner) {
    throw k.error(
        "reach_min_m",
        num(g.reach_min) + " is inside the unreachable core |link1 - link2| = " + num(inner));
  }
  if (!(g.reach_max > g.reach_min)) {
    throw k.error("reach_max_m", "must be greater than reach_min_m (" + num(g.reach_min) +
                                     "), got " + num(g.reach_max));
  }

  const config::Reader w = arm.section("workspace");
  w.reject_unknown_keys({"x_m", "y_m"});
  const std::vector<double> wx = w.numbers("x_m", {}, -10.0, 10.0, 2);
  const std::vector<double> wy = w.numbers("y_m", {}, -10.0, 10.0, 2);
  if (wx.size() != 2 || !(wx[0] < wx[1])) {
    throw w.error("x_m", "must be [min, max] with min < max");
  }
  if (wy.size() != 2 || !(wy[0] < wy[1])) {
    throw w.error("y_m", "must be [min, max] with min < max");
  }
  g.workspace_x_min = wx[0];
  g.workspace_x_max = wx[1];
  g.workspace_y_min = wy[0];
  g.workspace_y_max = wy[1];

  const config::Reader joints = arm.section("joints");
  joints.reject_unknown_keys(std::vector<std::string>(kJointNames.begin(), kJointNames.end()));
  std::array<JointLimits, kJointCount> limits{};
  std::array<EncoderScale, kJointCount> encoders{};
  const JointUnits rotary{-4.0 * kPi, 4.0 * kPi, 50.0, 1000.0};
  const JointUnits linear{-2.0, 2.0, 5.0, 100.0};
  for (std::size_t i = 0; i < kJointCount; ++i) {
    const bool is_rotary = i <= index(Joint::kWrist);
    limits[i] = read_joint(joints.section(kJointNames[i]), is_rotary ? rotary : linear, encoders[i],
                           cfg.motion.home[i]);
  }
  cfg.model = ArmModel(g, limits, encoders);

  const config::Reader m = arm.section("motion");
  m.reject_unknown_keys({"max_speed_mps", "max_accel_mps2", "max_yaw_rate_radps",
                         "max_yaw_accel_radps2", "max_time_scale", "work_height_m"});
  cfg.motion.cartesian.max_speed = m.required_number("max_speed_mps", 1e-4, 5.0);
  cfg.motion.cartesian.max_accel = m.required_number("max_accel_mps2", 1e-4, 50.0);
  cfg.motion.cartesian.max_yaw_rate = m.required_number("max_yaw_rate_radps", 1e-4, 50.0);
  cfg.motion.cartesian.max_yaw_accel = m.required_number("max_yaw_accel_radps2", 1e-4, 500.0);
  cfg.motion.max_time_scale = m.number("max_time_scale", 4.0, 1.0, 100.0);
  const JointLimits& grip = limits[index(Joint::kGripper)];
  const JointLimits& lift = limits[index(Joint::kLift)];
  // The jaw's open and closed gaps come from the cell's gripper description; they must lie in the
  // gripper joint's range, and the joint must be at least as fast as the jaw.
  const config::Reader gripper_joint = joints.section("gripper");
  for (const double gap : {gripper.jaw_open_m, gripper.jaw_closed_m}) {
    if (gap < grip.min || gap > grip.max)
      throw gripper_joint.error("max", "the gripper's jaw gap " + num(gap) +
                                           " m lies outside the joint range [" + num(grip.min) +
                                           ", " + num(grip.max) + "]");
  }
  if (grip.max_vel < gripper.jaw_speed_mps)
    throw gripper_joint.error("max_vel", "value " + num(grip.max_vel) +
                                             " is slower than the gripper's jaw_speed_mps (" +
                                             num(gripper.jaw_speed_mps) + ")");
  cfg.motion.jaw_open = gripper.jaw_open_m;
  cfg.motion.jaw_closed = gripper.jaw_closed_m;
  cfg.motion.work_height = m.required_number("work_height_m", lift.min, lift.max);

  const config::Reader c = arm.optional_section("control");
  c.reject_unknown_keys({"rate_hz", "bus_load_limit"});
  cfg.control.rate_hz = c.number("rate_hz", 250.0, 1.0, 1000.0);
  cfg.control.bus_load_limit = c.number("bus_load_limit", 0.6, 0.05, 1.0);

  // Home must be a reachable, in-limit pose: FK of home inside the workspace.
  const PlanarPose home_pose = cfg.model.forward(cfg.motion.home);
  if (cfg.model.check_workspace(home_pose) != IkStatus::kOk) {
    throw joints.error("shoulder", "home joints put the tool at x " + num(home_pose.x) + " m, y " +
                                       num(home_pose.y) +
                                       " m: " + to_string(cfg.model.check_workspace(home_pose)));
  }
  return cfg;
}

ArmConfig load_arm_config(const std::string& path) {
  const config::Reader root = config::Reader::load_file(path);
  return read_arm_config(root.section("arm"), config::read_gripper_spec(root.section("gripper")));
}

}  // namespace rhp::hal::arm
