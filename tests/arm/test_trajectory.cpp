// Planner actions to per-cycle setpoints: straight line, Cartesian and joint limits respected
// per cycle (finite differences, measured here independently of the planner's own check), jaw
// phase, refusals before motion.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "arm_fixture.h"
#include "rhp/hal/arm/trajectory.h"

namespace rhp::hal::arm {
namespace {

constexpr double kPeriod = 0.004;  // 250 Hz

// The setpoints the control loop would command: cycle 0 is the start, cycle k at t = k*period.
std::vector<JointVector> samples(const Trajectory& t, double period) {
  std::vector<JointVector> out{t.start()};
  const std::uint64_t n = t.cycle_count(period);
  for (std::uint64_t k = 1; k <= n; ++k) {
    JointVector q{};
    EXPECT_TRUE(t.setpoint(std::min(k * period, t.duration()), out.back(), q));
    out.push_back(q);
  }
  out.push_back(out.back());  // at rest after the end
  return out;
}

void expect_joint_limits_per_cycle(const std::vector<JointVector>& s, const ArmModel& m,
                                   double period) {
  JointVector prev_vel{};
  for (std::size_t k = 1; k < s.size(); ++k) {
    EXPECT_TRUE(m.within_limits(s[k]));
    for (std::size_t j = 0; j < kJointCount; ++j) {
      const JointLimits& l = m.limits(static_cast<Joint>(j));
      const double v = (s[k][j] - s[k - 1][j]) / period;
      const double a = (v - prev_vel[j]) / period;
      EXPECT_LE(std::fabs(v), l.max_vel * (1 + 1e-6)) << kJointNames[j] << " cycle " << k;
      EXPECT_LE(std::fabs(a), l.max_acc * (1 + 1e-6)) << kJointNames[j] << " cycle " << k;
      prev_vel[j] = v;
    }
  }
}

JointVector at_pose(const ArmConfig& cfg, const PlanarPose& p) {
  const IkResult ik = cfg.model.inverse(p, cfg.motion.home);
  EXPECT_EQ(ik.status, IkStatus::kOk);
  JointVector q = ik.q;
  q[index(Joint::kLift)] = cfg.motion.work_height;
  return q;
}

TEST(Profile, TrapezoidAndTriangleReachOneWithinLimits) {
  for (auto [rate, accel] : {std::pair{0.5, 2.0}, std::pair{10.0, 1.0}}) {
    const UnitProfile p = UnitProfile::make(rate, accel);
    EXPECT_DOUBLE_EQ(p.position(0.0), 0.0);
    EXPECT_NEAR(p.position(p.duration), 1.0, 1e-12);
    EXPECT_LE(p.peak_rate, rate + 1e-12);
    const double dt = 1e-4;
    for (double t = 0; t < p.duration; t += dt) {
      EXPECT_LE((p.position(t + dt) - p.position(t)) / dt, rate * (1 + 1e-9));
    }
  }
}

TEST(Trajectory, StraightLineAtBoundedSpeedEndsOnTarget) {
  const ArmConfig cfg = testing::good_config();
  const ArmModel& m = cfg.model;
  const JointVector start = at_pose(cfg, {-0.2, -0.1, 0.3});
  const CellAction action{{0.15, 0.2, -0.4}, JawCommand::kKeep};
  const Trajectory t = plan_action(m, cfg.motion, start, action, kPeriod);
  EXPECT_EQ(t.kind(), Trajectory::Kind::kCartesian);
  const auto s = samples(t, kPeriod);
  const PlanarPose from = m.forward(start);
  const double lx = action.target.x - from.x;
  const double ly = action.target.y - from.y;
  const double length = std::hypot(lx, ly);
  double prev_speed = 0.0;
  double peak_speed = 0.0;
  for (std::size_t k = 1; k < s.size(); ++k) {
    const PlanarPose a = m.forward(s[k - 1]);
    const PlanarPose b = m.forward(s[k]);
    // On the line: perpendicular distance from the start-target segment.
    const double cross = ((b.x - from.x) * ly - (b.y - from.y) * lx) / length;
    EXPECT_NEAR(cross, 0.0, 1e-9) << "cycle " << k;
    const double speed = std::hypot(b.x - a.x, b.y - a.y) / kPeriod;
    EXPECT_LE(speed, cfg.motion.cartesian.max_speed * (1 + 1e-6)) << "cycle " << k;
    EXPECT_LE(std::fabs(speed - prev_speed) / kPeriod, cfg.motion.cartesian.max_accel * (1 + 1e-6))
        << "cycle " << k;
    EXPECT_LE(std::fabs(wrap_angle(b.yaw - a.yaw)) / kPeriod,
              cfg.motion.cartesian.max_yaw_rate * (1 + 1e-6));
    peak_speed = std::max(peak_speed, speed);
    prev_speed = speed;
  }
  EXPECT_GT(peak_speed, 0.9 * cfg.motion.cartesian.max_speed)
      << "the move reaches its cruise speed";
  const PlanarPose end = m.forward(s.back());
  EXPECT_NEAR(end.x, action.target.x, 1e-9);
  EXPECT_NEAR(end.y, action.target.y, 1e-9);
  EXPECT_NEAR(wrap_angle(end.yaw - action.target.yaw), 0.0, 1e-9);
  EXPECT_EQ(s.back()[index(Joint::kLift)], start[index(Joint::kLift)]);
  expect_joint_limits_per_cycle(s, m, kPeriod);
}

TEST(Trajectory, JawClosesAfterTheMotion) {
  const ArmConfig cfg = testing::good_config();
  JointVector start = at_pose(cfg, {0.0, 0.0, 0.0});
  start[index(Joint::kGripper)] = cfg.motion.jaw_open;
  const Trajectory t =
      plan_action(cfg.model, cfg.motion, start, {{0.05, 0.0, 0.0}, JawCommand::kClose}, kPeriod);
  const auto s = samples(t, kPeriod);
  const auto motion_cycles = static_cast<std::size_t>(std::floor(t.motion_duration() / kPeriod));
  for (std::size_t k = 0; k <= motion_cycles; ++k) {
    EXPECT_DOUBLE_EQ(s[k][index(Joint::kGripper)], cfg.motion.jaw_open) << "cycle " << k;
  }
  EXPECT_NEAR(s.back()[index(Joint::kGripper)], cfg.motion.jaw_closed, 1e-12);
  EXPECT_GT(t.duration(), t.motion_duration());
  expect_joint_limits_per_cycle(s, cfg.model, kPeriod);
}

TEST(Trajectory, SlowsDownToMeetJointLimitsPerCycleAt1kHz) {
  ArmConfig cfg = testing::good_config();
  auto limits = cfg.model.limits();
  limits[index(Joint::kWrist)].max_vel = 0.3;  // the yaw turn alone needs 1 rad/s
  limits[index(Joint::kWrist)].max_acc = 1.0;
  const ArmModel m(cfg.model.geometry(), limits, {});
  const JointVector start = at_pose(cfg, {0.0, 0.0, 0.0});
  cfg.motion.max_time_scale = 50.0;
  const Trajectory t =
      plan_action(m, cfg.motion, start, {{0.1, 0.05, 1.0}, JawCommand::kKeep}, 0.001);
  EXPECT_GT(t.time_scale(), 2.0);
  expect_joint_limits_per_cycle(samples(t, 0.001), m, 0.001);
}

TEST(Trajectory, SlowsDownWhenAccelerationIsTheBindingLimit) {
  ArmConfig cfg = testing::good_config();
  auto limits = cfg.model.limits();
  limits[index(Joint::kWrist)].max_acc = 0.5;  // the yaw turn alone accelerates at 4 rad/s^2
  const ArmModel m(cfg.model.geometry(), limits, {});
  const JointVector start = at_pose(cfg, {0.0, 0.0, 0.0});
  cfg.motion.max_time_scale = 50.0;
  const Trajectory t =
      plan_action(m, cfg.motion, start, {{0.0, 0.0, 1.0}, JawCommand::kKeep}, kPeriod);
  EXPECT_GT(t.time_scale(), 2.0);
  expect_joint_limits_per_cycle(samples(t, kPeriod), m, kPeriod);
}

TEST(Trajectory, RefusesLimitViolationBeyondTheAllowedSlowDown) {
  ArmConfig cfg = testing::good_config();
  auto limits = cfg.model.limits();
  limits[index(Joint::kWrist)].max_vel = 0.3;
  const ArmModel m(cfg.model.geometry(), limits, {});
  cfg.motion.max_time_scale = 1.0;
  const JointVector start = at_pose(cfg, {0.0, 0.0, 0.0});
  try {
    (void)plan_action(m, cfg.motion, start, {{0.0, 0.0, 1.0}, JawCommand::kKeep}, kPeriod);
    FAIL() << "accepted";
  } catch (const MotionRefused& e) {
    EXPECT_NE(std::string(e.what()).find("wrist velocity"), std::string::npos) << e.what();
  }
}

TEST(Trajectory, RefusesUnreachableTargetsAndPathsThroughTheCore) {
  const ArmConfig cfg = testing::good_config();
  const JointVector start = at_pose(cfg, {0.0, 0.0, 0.0});
  EXPECT_THROW((void)plan_action(cfg.model, cfg.motion, start, {{0.6, 0.0, 0.0}, JawCommand::kKeep},
                                 kPeriod),
               MotionRefused);
  // Both ends reachable, the straight line between them passes within reach_min of the shoulder.
  ArmGeometry g = cfg.model.geometry();
  g.reach_min = 0.2;
  const ArmModel m(g, cfg.model.limits(), {});
  const IkResult a = m.inverse({-0.3, -0.38, 0.0}, cfg.motion.home);
  ASSERT_EQ(a.status, IkStatus::kOk);
  try {
    (void)plan_action(m, cfg.motion, a.q, {{0.3, -0.38, 0.0}, JawCommand::kKeep}, kPeriod);
    FAIL() << "accepted";
  } catch (const MotionRefused& e) {
    EXPECT_NE(std::string(e.what()).find("inverse kinematics"), std::string::npos) << e.what();
  }
}

TEST(Trajectory, JointMoveHomeIsSynchronisedAndWithinLimits) {
  const ArmConfig cfg = testing::good_config();
  const JointVector start = at_pose(cfg, {0.2, 0.25, 1.0});
  const Trajectory t = plan_joint_move(cfg.model, start, cfg.motion.home, kPeriod, 0.5);
  const auto s = samples(t, kPeriod);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    EXPECT_NEAR(s.back()[j], cfg.motion.home[j], 1e-12);
  }
  expect_joint_limits_per_cycle(s, cfg.model, kPeriod);
  JointVector bad = cfg.motion.home;
  bad[index(Joint::kLift)] = 0.5;
  EXPECT_THROW((void)plan_joint_move(cfg.model, start, bad, kPeriod), MotionRefused);
}

}  // namespace
}  // namespace rhp::hal::arm
