// Closed-form FK/IK of the SCARA arm: round trips, branches, workspace and limit refusals,
// encoder scaling.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "arm_fixture.h"
#include "rhp/hal/arm/arm_model.h"

namespace rhp::hal::arm {
namespace {

using testing::good_config;

TEST(Kinematics, IkThenFkReturnsThePoseOverTheWorkspace) {
  const ArmConfig cfg = good_config();
  const ArmModel& m = cfg.model;
  int solved = 0;
  for (double x = -0.38; x <= 0.38 + 1e-9; x += 0.04) {
    for (double y = -0.38; y <= 0.38 + 1e-9; y += 0.04) {
      for (double yaw : {-2.5, -0.7, 0.0, 1.1, 3.0}) {
        const PlanarPose pose{x, y, yaw};
        const IkResult ik = m.inverse(pose, cfg.motion.home);
        if (m.check_workspace(pose) != IkStatus::kOk) {
          EXPECT_NE(ik.status, IkStatus::kOk);
          continue;
        }
        ASSERT_EQ(ik.status, IkStatus::kOk)
            << x << " " << y << " " << yaw << ": " << to_string(ik.status);
        const PlanarPose back = m.forward(ik.q);
        EXPECT_NEAR(back.x, x, 1e-9);
        EXPECT_NEAR(back.y, y, 1e-9);
        EXPECT_NEAR(wrap_angle(back.yaw - yaw), 0.0, 1e-9);
        EXPECT_TRUE(m.within_limits(ik.q));
        EXPECT_GE(ik.q[index(Joint::kElbow)], 0.0) << "configured elbow branch is positive";
        ++solved;
      }
    }
  }
  EXPECT_GT(solved, 1000);
}

TEST(Kinematics, FkThenIkReturnsTheJointsOnBothBranches) {
  ArmConfig cfg = good_config();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (ElbowBranch branch : {ElbowBranch::kPositive, ElbowBranch::kNegative}) {
    ArmGeometry g = cfg.model.geometry();
    g.elbow = branch;
    // A large rectangle so that only reach and joint limits matter here.
    g.workspace_x_min = g.workspace_y_min = -5.0;
    g.workspace_x_max = g.workspace_y_max = 5.0;
    const ArmModel m(g, cfg.model.limits(), {});
    int checked = 0;
    for (int i = 0; i < 2000; ++i) {
      JointVector q{2.4 * u(rng), 2.9 * u(rng), 4.5 * u(rng), 0.05, 0.04};
      q[index(Joint::kElbow)] =
          std::fabs(q[index(Joint::kElbow)]) * (branch == ElbowBranch::kPositive ? 1 : -1);
      const PlanarPose pose = m.forward(q);
      if (m.check_workspace(pose) != IkStatus::kOk) {
        continue;
      }
      const IkResult ik = m.inverse(pose, q);
      ASSERT_EQ(ik.status, IkStatus::kOk);
      for (std::size_t j = 0; j < 3; ++j) {
        EXPECT_NEAR(ik.q[j], q[j], 1e-7) << "joint " << kJointNames[j];
      }
      EXPECT_EQ(ik.q[index(Joint::kLift)], q[index(Joint::kLift)]);
      ++checked;
    }
    EXPECT_GT(checked, 500);
  }
}

TEST(Kinematics, RefusesPosesOutsideWorkspaceOrReach) {
  const ArmConfig cfg = good_config();
  const ArmModel& m = cfg.model;
  const JointVector& ref = cfg.motion.home;
  EXPECT_EQ(m.inverse({0.5, 0.0, 0.0}, ref).status, IkStatus::kOutsideWorkspace);
  EXPECT_EQ(m.inverse({0.0, -0.45, 0.0}, ref).status, IkStatus::kOutsideWorkspace);
  EXPECT_EQ(m.inverse({NAN, 0.0, 0.0}, ref).status, IkStatus::kNotFinite);

  ArmGeometry g = m.geometry();
  g.workspace_y_min = -1.0;
  const ArmModel wide(g, m.limits(), {});
  // 0.1 m from the shoulder axis: inside reach_min (0.15).
  EXPECT_EQ(wide.inverse({0.0, -0.45, 0.0}, ref).status, IkStatus::kOutsideReach);
  g.workspace_y_max = 2.0;
  const ArmModel wider(g, m.limits(), {});
  // 1.04 m from the shoulder axis: beyond reach_max (1.02) though within link1 + link2.
  EXPECT_EQ(wider.inverse({0.0, 0.49, 0.0}, ref).status, IkStatus::kOutsideReach);
}

TEST(Kinematics, RefusesSolutionsOutsideJointLimits) {
  const ArmConfig cfg = good_config();
  auto limits = cfg.model.limits();
  limits[index(Joint::kElbow)].max = 1.0;  // folds less than the near-base poses need
  const ArmModel m(cfg.model.geometry(), limits, {});
  const IkResult near = m.inverse({0.0, -0.3, 0.0}, cfg.motion.home);
  EXPECT_EQ(near.status, IkStatus::kJointLimit);
  EXPECT_EQ(near.joint, Joint::kElbow);

  limits = cfg.model.limits();
  limits[index(Joint::kWrist)] = {-0.1, 0.1, 1.0, 1.0};
  const ArmModel w(cfg.model.geometry(), limits, {});
  const IkResult wrist = w.inverse({0.0, 0.0, 3.0}, cfg.motion.home);
  EXPECT_EQ(wrist.status, IkStatus::kJointLimit);
  EXPECT_EQ(wrist.joint, Joint::kWrist);
}

TEST(Kinematics, WristPicksTheTurnNearestTheReference) {
  const ArmConfig cfg = good_config();
  const ArmModel& m = cfg.model;
  JointVector ref = cfg.motion.home;
  const IkResult a = m.inverse({0.1, 0.1, 0.0}, ref);
  ASSERT_EQ(a.status, IkStatus::kOk);
  ref = a.q;
  ref[index(Joint::kWrist)] += 6.0;  // a reference one turn away
  const IkResult b = m.inverse({0.1, 0.1, 0.0}, ref);
  ASSERT_EQ(b.status, IkStatus::kOk);
  const double two_pi = 2.0 * 3.14159265358979323846;
  EXPECT_NEAR(b.q[index(Joint::kWrist)] - a.q[index(Joint::kWrist)], two_pi, 1e-9);
}

TEST(Encoder, CountsRoundTripAndOverflowIsReported) {
  const ArmConfig cfg = good_config();
  const ArmModel& m = cfg.model;
  std::int32_t counts = 0;
  ASSERT_TRUE(m.to_counts(Joint::kShoulder, 1.0, counts));
  EXPECT_EQ(counts, 2086077);  // 2086076.6 counts/rad, rounded
  EXPECT_NEAR(m.from_counts(Joint::kShoulder, counts), 1.0, 1.0 / 2086076.6);
  ASSERT_TRUE(m.to_counts(Joint::kLift, 0.05, counts));
  EXPECT_EQ(counts, 655360);
  EXPECT_FALSE(m.to_counts(Joint::kShoulder, 2000.0, counts)) << "beyond int32 counts";

  std::array<EncoderScale, kJointCount> enc{};
  enc[0] = {-1000.0, 500.0};
  const ArmModel flipped(m.geometry(), m.limits(), enc);
  ASSERT_TRUE(flipped.to_counts(Joint::kShoulder, 0.25, counts));
  EXPECT_EQ(counts, 250);
  EXPECT_DOUBLE_EQ(flipped.from_counts(Joint::kShoulder, 250), 0.25);
}

}  // namespace
}  // namespace rhp::hal::arm
