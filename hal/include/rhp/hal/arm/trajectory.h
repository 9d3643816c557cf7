#pragma once
// Planner actions to per-cycle joint setpoints.
//
// An action (scene::CellAction) is a straight-line move of the tool centre in (x, y, yaw) of the
// cell frame, followed by an optional jaw change. The move follows one normalised trapezoidal
// profile s(t) in [0, 1], shared by position and yaw, so the path stays a straight line and both
// finish together; its peak speed and acceleration are the tightest of the Cartesian limits (linear
// m/s, m/s^2; yaw rad/s, rad/s^2). Joint setpoints come from closed-form IK at each control cycle.
//
// Before any motion, plan_action() samples the whole trajectory on the control period and checks
// every setpoint: reachable, inside the workspace, within joint position limits, drive counts
// representable, and per-cycle joint velocity and acceleration (finite differences from rest to
// rest) within limits. A move that breaks a velocity/acceleration limit is slowed down uniformly
// (time scale k: speeds / k, accelerations / k^2) up to MotionConfig::max_time_scale; beyond that,
// and for any position/reach violation, the action is refused with MotionRefused naming the
// limit, the joint and the numbers.
//
// Trajectory is a small trivially-copyable value (it embeds a copy of the ArmModel), so it can be
// handed to the control thread through a lock-free queue; setpoint() is noexcept and
// allocation-free.

#include <cstdint>
#include <stdexcept>
#include <string>

#include "rhp/hal/arm/arm_model.h"
#include "rhp/scene/action.h"

namespace rhp::hal::arm {

struct CartesianLimits {
  double max_speed = 0.1;      ///< m/s, tool centre along the line
  double max_accel = 0.5;      ///< m/s^2
  double max_yaw_rate = 1.0;   ///< rad/s
  double max_yaw_accel = 4.0;  ///< rad/s^2
};

struct MotionConfig {
  CartesianLimits cartesian;
  /// Largest uniform slow-down applied to meet joint velocity/acceleration limits (>= 1).
  double max_time_scale = 4.0;
  double jaw_open = 0.08;     ///< gripper opening when open, m
  double jaw_closed = 0.0;    ///< gripper opening when closed, m
  double work_height = 0.05;  ///< lift position for table work, m (home moves there)
  JointVector home{};         ///< joint position of `home`
};

/// The action as the arm executes it: the vocabulary's cell-frame action (rhp/scene/action.h;
/// scene::to_cell_action turns a planner's tool-frame action into one).
using scene::CellAction;
using scene::JawCommand;

/// Time-optimal rest-to-rest trapezoid of s from 0 to 1 with |ds/dt| <= max_rate and
/// |d2s/dt2| <= max_accel (both > 0); a triangle when the peak rate is not reached.
struct UnitProfile {
  double duration = 0.0;   ///< s
  double t_accel = 0.0;    ///< s, length of the acceleration (and deceleration) phase
  double peak_rate = 0.0;  ///< 1/s
  double accel = 0.0;      ///< 1/s^2

  [[nodiscard]] static UnitProfile make(double max_rate, double max_accel) noexcept;
  /// s(t), clamped: 0 before 0, 1 after duration.
  [[nodiscard]] double position(double t) const noexcept;
};

class Trajectory {
 public:
  enum class Kind : std::uint8_t { kHold, kCartesian, kJoint };

  /// Default: hold at all-zero joints (only as an empty slot value).
  Trajectory() = default;
  [[nodiscard]] static Trajectory hold(const ArmModel& model, const JointVector& q) noexcept;

  [[nodiscard]] Kind kind() const noexcept { return kind_; }
  /// Total time, s (motion phase plus jaw phase).
  [[nodiscard]] double duration() const noexcept { return motion_time_ + jaw_.duration; }
  [[nodiscard]] double motion_duration() const noexcept { return motion_time_; }
  [[nodiscard]] const JointVector& start() const noexcept { return start_; }
  [[nodiscard]] const JointVector& goal() const noexcept { return goal_; }
  /// Uniform slow-down that was applied to meet joint limits (1 = none).
  [[nodiscard]] double time_scale() const noexcept { return time_scale_; }

  /// Setpoint at time t (s since the start; clamped to [0, duration]). `reference` is the
  /// previous setpoint (start() for the first): IK picks the wrist/shoulder turn nearest to it.
  /// Returns false only if IK fails, which a trajectory from plan_action() does not do on its grid.
  [[nodiscard]] bool setpoint(double t, const JointVector& reference,
                              JointVector& q) const noexcept;

  /// Cycles from start to the final setpoint at control period `period_s`: ceil(duration/period).
  [[nodiscard]] std::uint64_t cycle_count(double period_s) const noexcept;

 private:
  friend Trajectory plan_action(const ArmModel&, const MotionConfig&, const JointVector&,
                                const CellAction&, double);
  friend Trajectory plan_joint_move(const ArmModel&, const JointVector&, const JointVector&, double,
                                    double);
  static Trajectory make_cartesian(const ArmModel& model, const JointVector& start,
                                   const PlanarPose& from, const PlanarPose& to,
                                   const UnitProfile& profile, double jaw_to,
                                   const UnitProfile& jaw_profile, double time_scale) noexcept;
  static Trajectory make_joint(const ArmModel& model, const JointVector& start,
                               const JointVector& goal, const UnitProfile& profile) noexcept;

  Kind kind_ = Kind::kHold;
  ArmModel model_;
  JointVector start_{};
  JointVector goal_{};
  PlanarPose pose_start_;
  double dx_ = 0.0;
  double dy_ = 0.0;
  double dyaw_ = 0.0;  ///< unwrapped yaw change, rad
  UnitProfile motion_;
  double motion_time_ = 0.0;
  UnitProfile jaw_;
  double jaw_from_ = 0.0;
  double jaw_to_ = 0.0;
  double time_scale_ = 1.0;
};

class MotionRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Peak per-cycle joint velocity and acceleration of a trajectory sampled at `period_s` by finite
/// differences, from rest before the start to rest after the end. Throws MotionRefused if a sample
/// fails IK, leaves the joint limits or does not fit the drive counts.
struct TrajectoryPeaks {
  JointVector max_abs_vel{};
  JointVector max_abs_acc{};
  JointVector max_abs_step{};  ///< largest change between consecutive setpoints
  std::uint64_t samples = 0;
};
[[nodiscard]] TrajectoryPeaks measure_trajectory(const Trajectory& trajectory,
                                                 const ArmModel& model, double period_s);

/// Plans `action` from the current joint position. Throws MotionRefused (reason, joint, numbers)
/// for an unreachable target, a path leaving the workspace or the joint limits, or a move that
/// would need a slow-down beyond max_time_scale. The lift stays where it is during the move.
[[nodiscard]] Trajectory plan_action(const ArmModel& model, const MotionConfig& motion,
                                     const JointVector& current, const CellAction& action,
                                     double period_s);

/// Synchronised joint-space move (all joints start and stop together) at `speed_fraction` (0, 1]
/// of each joint's velocity and acceleration limit. Throws MotionRefused if `goal` breaks a
/// position limit.
[[nodiscard]] Trajectory plan_joint_move(const ArmModel& model, const JointVector& current,
                                         const JointVector& goal, double period_s,
                                         double speed_fraction = 0.5);

}  // namespace rhp::hal::arm
