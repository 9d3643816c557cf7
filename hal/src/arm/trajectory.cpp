#include "rhp/hal/arm/trajectory.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>

namespace rhp::hal::arm {
namespace {

constexpr double kEps = 1e-12;
// Finite-difference checks allow this relative slack for rounding in IK and profile evaluation.
constexpr double kLimitSlack = 1e-6;

__attribute__((format(printf, 1, 2))) std::string fmt(const char* format, ...) {
  char text[256];
  va_list args;
  va_start(args, format);
  std::vsnprintf(text, sizeof(text), format, args);
  va_end(args);
  return text;
}

std::string pose_text(const PlanarPose& p) {
  return fmt("(x %.4f m, y %.4f m, yaw %.4f rad)", p.x, p.y, p.yaw);
}

}  // namespace

UnitProfile UnitProfile::make(double max_rate, double max_accel) noexcept {
  UnitProfile p;
  p.accel = max_accel;
  if (max_rate * max_rate / max_accel >= 1.0) {
    p.t_accel = std::sqrt(1.0 / max_accel);
    p.peak_rate = max_accel * p.t_accel;
    p.duration = 2.0 * p.t_accel;
  } else {
    p.t_accel = max_rate / max_accel;
    p.peak_rate = max_rate;
    p.duration = 1.0 / max_rate + p.t_accel;
  }
  return p;
}

double UnitProfile::position(double t) const noexcept {
  if (duration <= 0.0 || t >= duration) {
    return 1.0;
  }
  if (t <= 0.0) {
    return 0.0;
  }
  if (t < t_accel) {
    return 0.5 * accel * t * t;
  }
  if (t <= duration - t_accel) {
    return 0.5 * accel * t_accel * t_accel + peak_rate * (t - t_accel);
  }
  const double remaining = duration - t;
  return 1.0 - 0.5 * accel * remaining * remaining;
}

Trajectory Trajectory::hold(const ArmModel& model, const JointVector& q) noexcept {
  Trajectory t;
  t.kind_ = Kind::kHold;
  t.model_ = model;
  t.start_ = q;
  t.goal_ = q;
  t.pose_start_ = model.forward(q);
  t.jaw_from_ = t.jaw_to_ = q[index(Joint::kGripper)];
  return t;
}

Trajectory Trajectory::make_cartesian(const ArmModel& model, const JointVector& start,
                                      const PlanarPose& from, const PlanarPose& to,
                                      const UnitProfile& profile, double jaw_to,
                                      const UnitProfile& jaw_profile, double time_scale) noexcept {
  Trajectory t;
  t.kind_ = Kind::kCartesian;
  t.model_ = model;
  t.start_ = start;
  t.pose_start_ = from;
  t.dx_ = to.x - from.x;
  t.dy_ = to.y - from.y;
  t.dyaw_ = wrap_angle(to.yaw - from.yaw);
  t.motion_ = profile;
  t.motion_time_ = profile.duration;
  t.jaw_ = jaw_profile;
  t.jaw_from_ = start[index(Joint::kGripper)];
  t.jaw_to_ = jaw_to;
  t.time_scale_ = time_scale;
  t.goal_ = start;  // filled in by plan_action from the last sample
  return t;
}

Trajectory Trajectory::make_joint(const ArmModel& model, const JointVector& start,
                                  const JointVector& goal, const UnitProfile& profile) noexcept {
  Trajectory t;
  t.kind_ = Kind::kJoint;
  t.model_ = model;
  t.start_ = start;
  t.goal_ = goal;
  t.pose_start_ = model.forward(start);
  t.motion_ = profile;
  t.motion_time_ = profile.duration;
  t.jaw_from_ = t.jaw_to_ = goal[index(Joint::kGripper)];
  return t;
}

bool Trajectory::setpoint(double t, const JointVector& reference, JointVector& q) const noexcept {
  switch (kind_) {
    case Kind::kHold:
      q = start_;
      return true;
    case Kind::kJoint: {
      const double s = motion_.position(t);
      for (std::size_t i = 0; i < kJointCount; ++i) {
        q[i] = start_[i] + s * (goal_[i] - start_[i]);
      }
      return true;
    }
    case Kind::kCartesian: {
      const double s = motion_.position(t);
      PlanarPose pose;
      pose.x = pose_start_.x + s * dx_;
      pose.y = pose_start_.y + s * dy_;
      pose.yaw = pose_start_.yaw + s * dyaw_;
      const IkResult ik = model_.inverse(pose, reference);
      if (ik.status != IkStatus::kOk) {
        return false;
      }
      q = ik.q;
      q[index(Joint::kLift)] = start_[index(Joint::kLift)];
      q[index(Joint::kGripper)] =
          jaw_from_ + jaw_.position(t - motion_time_) * (jaw_to_ - jaw_from_);
      return true;
    }
  }
  return false;
}

std::uint64_t Trajectory::cycle_count(double period_s) const noexcept {
  return static_cast<std::uint64_t>(std::ceil(duration() / period_s - 1e-9));
}

TrajectoryPeaks measure_trajectory(const Trajectory& trajectory, const ArmModel& model,
                                   double period_s) {
  TrajectoryPeaks peaks;
  const std::uint64_t n = trajectory.cycle_count(period_s);
  JointVector prev = trajectory.start();
  JointVector prev_vel{};  // at rest before the start
  JointVector q{};
  // Samples 1..n are the commanded setpoints; sample n+1 repeats the goal (at rest after the end).
  for (std::uint64_t k = 1; k <= n + 1; ++k) {
    const double t = std::min(static_cast<double>(k) * period_s, trajectory.duration());
    if (!trajectory.setpoint(t, prev, q)) {
      PlanarPose pose = model.forward(prev);
      throw MotionRefused("setpoint " + std::to_string(k) + " of " + std::to_string(n) +
                          " fails inverse kinematics near " + pose_text(pose));
    }
    Joint bad = Joint::kShoulder;
    if (!model.within_limits(q, &bad)) {
      const JointLimits& l = model.limits(bad);
      throw MotionRefused(
          std::string("path leaves the ") + kJointNames[index(bad)] +
          " position limits: " + fmt("%.4f outside [%.4f, %.4f]", q[index(bad)], l.min, l.max));
    }
    for (std::size_t i = 0; i < kJointCount; ++i) {
      std::int32_t counts = 0;
      if (!model.to_counts(static_cast<Joint>(i), q[i], counts)) {
        throw MotionRefused(std::string(kJointNames[i]) + " position " + fmt("%.6f", q[i]) +
                            " does not fit the drive's int32 counts");
      }
      const double step = q[i] - prev[i];
      const double vel = step / period_s;
      const double acc = (vel - prev_vel[i]) / period_s;
      peaks.max_abs_step[i] = std::max(peaks.max_abs_step[i], std::fabs(step));
      peaks.max_abs_vel[i] = std::max(peaks.max_abs_vel[i], std::fabs(vel));
      peaks.max_abs_acc[i] = std::max(peaks.max_abs_acc[i], std::fabs(acc));
      prev_vel[i] = vel;
    }
    prev = q;
    ++peaks.samples;
  }
  // Coming to rest after the last sample.
  for (std::size_t i = 0; i < kJointCount; ++i) {
    peaks.max_abs_acc[i] = std::max(peaks.max_abs_acc[i], std::fabs(prev_vel[i]) / period_s);
  }
  return peaks;
}

namespace {

// Largest ratio of measured peak to limit, over joints, for velocity and acceleration.
struct LimitRatios {
  double vel = 0.0;
  double acc = 0.0;
  Joint vel_joint = Joint::kShoulder;
  Joint acc_joint = Joint::kShoulder;
};

LimitRatios limit_ratios(const TrajectoryPeaks& peaks, const ArmModel& model) {
  LimitRatios r;
  for (std::size_t i = 0; i < kJointCount; ++i) {
    const JointLimits& l = model.limits(static_cast<Joint>(i));
    const double rv = peaks.max_abs_vel[i] / l.max_vel;
    const double ra = peaks.max_abs_acc[i] / l.max_acc;
    if (rv > r.vel) {
      r.vel = rv;
      r.vel_joint = static_cast<Joint>(i);
    }
    if (ra > r.acc) {
      r.acc = ra;
      r.acc_joint = static_cast<Joint>(i);
    }
  }
  return r;
}

void require_positive(double value, const char* what) {
  if (!(value > 0.0) || !std::isfinite(value)) {
    throw MotionRefused(std::string(what) + " must be positive and finite, got " +
                        fmt("%g", value));
  }
}

}  // namespace

Trajectory plan_action(const ArmModel& model, const MotionConfig& motion,
                       const JointVector& current, const CellAction& action, double period_s) {
  require_positive(period_s, "control period");
  const CartesianLimits& c = motion.cartesian;
  require_positive(c.max_speed, "max speed");
  require_positive(c.max_accel, "max acceleration");
  require_positive(c.max_yaw_rate, "max yaw rate");
  require_positive(c.max_yaw_accel, "max yaw acceleration");

  Joint bad = Joint::kShoulder;
  if (!model.within_limits(current, &bad)) {
    throw MotionRefused(std::string("current ") + kJointNames[index(bad)] + " position " +
                        fmt("%.4f", current[index(bad)]) + " is outside its limits");
  }
  const PlanarPose from = model.forward(current);
  const PlanarPose& to = action.target;
  const IkResult goal = model.inverse(to, current);
  if (goal.status != IkStatus::kOk) {
    std::string why = to_string(goal.status);
    if (goal.status == IkStatus::kJointLimit) {
      why += std::string(" (") + kJointNames[index(goal.joint)] + ")";
    }
    throw MotionRefused("target " + pose_text(to) + " refused: " + why);
  }

  double jaw_to = current[index(Joint::kGripper)];
  if (action.jaw == JawCommand::kOpen) {
    jaw_to = motion.jaw_open;
  } else if (action.jaw == JawCommand::kClose) {
    jaw_to = motion.jaw_closed;
  }
  const JointLimits& gl = model.limits(Joint::kGripper);
  if (jaw_to < gl.min || jaw_to > gl.max) {
    throw MotionRefused(
        fmt("jaw target %.4f m outside the gripper limits [%.4f, %.4f]", jaw_to, gl.min, gl.max));
  }
  const double jaw_distance = std::fabs(jaw_to - current[index(Joint::kGripper)]);
  const UnitProfile jaw_profile =
      jaw_distance < kEps ? UnitProfile{}
                          : UnitProfile::make(gl.max_vel / jaw_distance, gl.max_acc / jaw_distance);

  const double length = std::hypot(to.x - from.x, to.y - from.y);
  const double turn = std::fabs(wrap_angle(to.yaw - from.yaw));
  double rate = std::numeric_limits<double>::infinity();
  double accel = std::numeric_limits<double>::infinity();
  if (length > kEps) {
    rate = std::min(rate, c.max_speed / length);
    accel = std::min(accel, c.max_accel / length);
  }
  if (turn > kEps) {
    rate = std::min(rate, c.max_yaw_rate / turn);
    accel = std::min(accel, c.max_yaw_accel / turn);
  }
  const bool moves = std::isfinite(rate);

  double scale = 1.0;
  for (int attempt = 0; attempt < 12; ++attempt) {
    const UnitProfile profile =
        moves ? UnitProfile::make(rate / scale, accel / (scale * scale)) : UnitProfile{};
    Trajectory trajectory =
        Trajectory::make_cartesian(model, current, from, to, profile, jaw_to, jaw_profile, scale);
    const TrajectoryPeaks peaks = measure_trajectory(trajectory, model, period_s);
    const LimitRatios ratios = limit_ratios(peaks, model);
    const double needed = std::max(ratios.vel, std::sqrt(ratios.acc));
    if (needed <= 1.0 + kLimitSlack) {
      JointVector q = current;
      JointVector prev = current;
      const std::uint64_t n = trajectory.cycle_count(period_s);
      for (std::uint64_t k = 1; k <= n; ++k) {
        const double t = std::min(static_cast<double>(k) * period_s, trajectory.duration());
        (void)trajectory.setpoint(t, prev, q);
        prev = q;
      }
      trajectory.goal_ = q;
      return trajectory;
    }
    if (!moves || scale * needed > motion.max_time_scale * (1.0 + kLimitSlack)) {
      const bool vel_bound = ratios.vel >= std::sqrt(ratios.acc);
      const Joint j = vel_bound ? ratios.vel_joint : ratios.acc_joint;
      const JointLimits& l = model.limits(j);
      const double peak = vel_bound ? peaks.max_abs_vel[index(j)] : peaks.max_abs_acc[index(j)];
      throw MotionRefused(
          "move " + pose_text(from) + " -> " + pose_text(to) +
          " refused: " + kJointNames[index(j)] + (vel_bound ? " velocity " : " acceleration ") +
          fmt("%.3f exceeds its limit %.3f", peak, vel_bound ? l.max_vel : l.max_acc) +
          fmt(" even slowed down %.2fx (max_time_scale %.2f)", scale, motion.max_time_scale));
    }
    // Slow down a little beyond the estimate: finite differences of the IK path are not exactly
    // homogeneous in the time scale near the acceleration switch points.
    scale = std::min(scale * needed * 1.01, motion.max_time_scale);
  }
  throw MotionRefused("move " + pose_text(from) + " -> " + pose_text(to) +
                      " refused: time scaling did not converge");
}

Trajectory plan_joint_move(const ArmModel& model, const JointVector& current,
                           const JointVector& goal, double period_s, double speed_fraction) {
  require_positive(period_s, "control period");
  if (!(speed_fraction > 0.0 && speed_fraction <= 1.0)) {
    throw MotionRefused(fmt("speed fraction %g outside (0, 1]", speed_fraction));
  }
  Joint bad = Joint::kShoulder;
  if (!model.within_limits(goal, &bad)) {
    const JointLimits& l = model.limits(bad);
    throw MotionRefused(std::string("goal ") + kJointNames[index(bad)] + " position " +
                        fmt("%.4f outside [%.4f, %.4f]", goal[index(bad)], l.min, l.max));
  }
  double rate = std::numeric_limits<double>::infinity();
  double accel = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < kJointCount; ++i) {
    const double d = std::fabs(goal[i] - current[i]);
    if (d > kEps) {
      const JointLimits& l = model.limits(static_cast<Joint>(i));
      rate = std::min(rate, speed_fraction * l.max_vel / d);
      accel = std::min(accel, speed_fraction * l.max_acc / d);
    }
  }
  const UnitProfile profile = std::isfinite(rate) ? UnitProfile::make(rate, accel) : UnitProfile{};
  return Trajectory::make_joint(model, current, goal, profile);
}

}  // namespace rhp::hal::arm
