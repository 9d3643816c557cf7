// ArmMotion: trajectories execute on the deadline grid, skipped periods advance the motion, a
// stale trajectory (start away from the held setpoint) is rejected.
#include <gtest/gtest.h>

#include "rhp/hal/arm/arm_config.h"
#include "rhp/rt/arm_motion.h"

namespace rhp::rt {
namespace {

using namespace rhp::hal::arm;

ArmConfig cfg() {
  return load_arm_config(std::string(RHP_TEST_DATA_DIR) + "/arm_good.yaml");
}

CycleContext ctx(std::uint64_t period_index) {
  CycleContext c;
  c.period_index = period_index;
  c.period_ns = 4'000'000;
  return c;
}

TEST(ArmMotion, FollowsTheTrajectoryOnTheGridAndHoldsItsGoal) {
  const ArmConfig c = cfg();
  const JointVector home = c.motion.home;
  ArmMotion motion(c.model, home);
  const PlanarPose pose = c.model.forward(home);
  const Trajectory t = plan_action(
      c.model, c.motion, home,
      scene::CellAction{{pose.x + 0.05, pose.y + 0.05, pose.yaw + 0.2}, JawCommand::kClose}, 0.004);
  ASSERT_TRUE(motion.submit(t));
  bool ok = false;
  std::uint64_t p = 100;
  (void)motion.step(ctx(p), ok);  // picks it up: sample 1
  ASSERT_TRUE(ok);
  EXPECT_EQ(motion.started(), 1U);
  JointVector expected{};
  JointVector ref = t.start();
  ASSERT_TRUE(t.setpoint(0.004, ref, expected));
  EXPECT_EQ(motion.setpoint(), expected);
  // Skip two periods: the next setpoint is sample 4, not sample 2.
  p += 3;
  (void)motion.step(ctx(p), ok);
  ref = expected;
  ASSERT_TRUE(t.setpoint(4 * 0.004, ref, expected));
  EXPECT_EQ(motion.setpoint(), expected);
  const std::uint64_t n = t.cycle_count(0.004);
  for (std::uint64_t k = 5; k <= n + 10; ++k) {
    (void)motion.step(ctx(++p), ok);
    ASSERT_TRUE(ok);
  }
  EXPECT_EQ(motion.completed(), 1U);
  EXPECT_FALSE(motion.active());
  for (std::size_t j = 0; j < kJointCount; ++j) {
    EXPECT_NEAR(motion.setpoint()[j], t.goal()[j], 1e-9);
  }
}

TEST(ArmMotion, RejectsATrajectoryThatDoesNotStartAtTheHeldSetpoint) {
  const ArmConfig c = cfg();
  JointVector held = c.motion.home;
  ArmMotion motion(c.model, held, 1e-3);
  JointVector elsewhere = held;
  elsewhere[index(Joint::kShoulder)] += 0.01;
  ASSERT_TRUE(motion.submit(plan_joint_move(c.model, elsewhere, held, 0.004)));
  bool ok = false;
  const JointVector q = motion.step(ctx(1), ok);
  EXPECT_TRUE(ok);
  EXPECT_EQ(q, held);
  EXPECT_EQ(motion.rejected(), 1U);
  EXPECT_EQ(motion.started(), 0U);
}

TEST(ArmMotion, AResetHoldDropsTheQueuedTrajectoriesPlannedFromTheOldHold) {
  // A fault stops the arm mid-action with the next action queued behind it; after the fault
  // reset and enable the hold is the measured pose, and the queued action must not run into it.
  const ArmConfig c = cfg();
  const JointVector home = c.motion.home;
  ArmMotion motion(c.model, home, 1e-3);
  const PlanarPose pose = c.model.forward(home);
  const Trajectory first =
      plan_action(c.model, c.motion, home,
                  scene::CellAction{{pose.x + 0.05, pose.y, pose.yaw}, JawCommand::kKeep}, 0.004);
  const Trajectory second = plan_action(
      c.model, c.motion, first.goal(),
      scene::CellAction{{pose.x + 0.05, pose.y + 0.05, pose.yaw}, JawCommand::kKeep}, 0.004);
  ASSERT_TRUE(motion.submit(first));
  ASSERT_TRUE(motion.submit(second));
  bool ok = false;
  (void)motion.step(ctx(1), ok);
  (void)motion.step(ctx(2), ok);
  ASSERT_TRUE(motion.active());
  JointVector stopped = motion.setpoint();  // where the quick stop left the arm
  motion.reset_hold(stopped);
  EXPECT_FALSE(motion.active());
  EXPECT_EQ(motion.completed(), 1U) << "the active one ended";
  EXPECT_EQ(motion.rejected(), 1U) << "the queued one was refused";
  EXPECT_EQ(motion.completed() + motion.rejected(), motion.submitted()) << "nothing is pending";
  for (std::uint64_t p = 3; p < 50; ++p) {
    EXPECT_EQ(motion.step(ctx(p), ok), stopped) << "the arm holds at the new hold";
  }
  EXPECT_EQ(motion.started(), 1U) << "the queued trajectory never started";
  // A trajectory planned from the new hold runs.
  ASSERT_TRUE(motion.submit(
      plan_action(c.model, c.motion, stopped,
                  scene::CellAction{{pose.x, pose.y, pose.yaw}, JawCommand::kKeep}, 0.004)));
  (void)motion.step(ctx(60), ok);
  EXPECT_TRUE(motion.active());
  EXPECT_EQ(motion.started(), 2U);
}

TEST(ArmMotion, QueueIsBoundedAndNeverBlocks) {
  const ArmConfig c = cfg();
  ArmMotion motion(c.model, c.motion.home);
  const Trajectory hold = Trajectory::hold(c.model, c.motion.home);
  int accepted = 0;
  for (int i = 0; i < 10; ++i) {
    accepted += motion.submit(hold) ? 1 : 0;
  }
  EXPECT_EQ(accepted, 4);
}

}  // namespace
}  // namespace rhp::rt
