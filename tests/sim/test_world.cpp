#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <thread>

#include "rhp/sim/episode.h"
#include "rhp/sim/real_to_sim.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::sim {
namespace {

/// Bitwise equality of two snapshots (not ==: -0.0 vs 0.0 and NaNs would hide differences).
bool bitwise_equal(const WorldSnapshot& a, const WorldSnapshot& b) {
  if (a.objects.size() != b.objects.size()) return false;
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    if (std::memcmp(&a.objects[i], &b.objects[i], sizeof(WorldSnapshot::Body)) != 0) return false;
  }
  if (std::memcmp(a.gripper.data(), b.gripper.data(), sizeof(a.gripper)) != 0) return false;
  return std::memcmp(&a.gripper_x, &b.gripper_x, sizeof(double)) == 0 &&
         std::memcmp(&a.gripper_y, &b.gripper_y, sizeof(double)) == 0 &&
         std::memcmp(&a.gripper_yaw, &b.gripper_yaw, sizeof(double)) == 0 &&
         a.jaw_gap == b.jaw_gap && a.jaw_closed == b.jaw_closed && a.grasped == b.grasped &&
         a.steps == b.steps;
}

std::vector<Action> random_actions(int n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Action> actions;
  for (int i = 0; i < n; ++i) {
    Action a{rng.uniform(-0.12, 0.12), rng.uniform(-0.12, 0.12), rng.uniform(-0.6, 0.6),
             JawCommand::kKeep};
    const double j = rng.uniform();
    if (j < 0.15) a.jaw = JawCommand::kClose;
    if (j > 0.85) a.jaw = JawCommand::kOpen;
    actions.push_back(a);
  }
  return actions;
}

/// A task with one box target at (x, y) and the gripper facing it from `standoff` behind (-x).
Task single_object_task(double x, double y, double standoff) {
  Task t;
  ObjectSpec target;
  target.shape = ShapeKind::kBox;
  target.size_x = target.size_y = 0.04;
  target.height = 0.05;
  target.mass_kg = 0.1;
  target.friction = 0.5;
  target.x = x;
  target.y = y;
  t.objects.push_back(target);
  t.region_x = -0.2;
  t.region_y = -0.2;
  t.region_radius = 0.06;
  t.gripper_x = x - standoff;
  t.gripper_y = y;
  t.gripper_yaw = 0.0;
  return t;
}

/// Moves the gripper to a pre-push pose and pushes the first object along +x.
void push_along_x(World& world, double distance) {
  while (distance > 1e-9) {
    const double d = std::min(distance, 0.15);
    world.execute({d, 0.0, 0.0, JawCommand::kKeep});
    distance -= d;
  }
}

class WorldTest : public ::testing::Test {
 protected:
  SimConfig config_;
  Task task_ = TaskGenerator(config_.task, config_.world).generate(42, 4);
};

TEST_F(WorldTest, SameActionsGiveBitIdenticalTrajectories) {
  World a(task_, config_.world);
  World b(task_, config_.world);
  for (const Action& action : random_actions(12, 1)) {
    a.execute(action);
    b.execute(action);
    ASSERT_TRUE(bitwise_equal(a.snapshot(), b.snapshot()));
  }
}

TEST_F(WorldTest, RestoreThenReplayReproducesTheTrajectoryBitForBit) {
  World world(task_, config_.world);
  for (const Action& action : random_actions(3, 2)) world.execute(action);
  const WorldSnapshot root = world.snapshot();
  const std::vector<Action> replay = random_actions(8, 3);

  std::vector<WorldSnapshot> first;
  world.restore(root);
  for (const Action& action : replay) {
    world.execute(action);
    first.push_back(world.snapshot());
  }
  // Run something else in between, to show restore really resets everything.
  for (const Action& action : random_actions(5, 4)) world.execute(action);
  world.restore(root);
  for (std::size_t i = 0; i < replay.size(); ++i) {
    world.execute(replay[i]);
    ASSERT_TRUE(bitwise_equal(world.snapshot(), first[i])) << "diverged at action " << i;
  }
  // A snapshot is restored with its grasp, the same in another World of the task (compared
  // restore-to-restore: setting a rotation renormalises it).
  const WorldSnapshot last = world.snapshot();
  World other(task_, config_.world);
  other.restore(last);
  world.restore(last);
  EXPECT_TRUE(bitwise_equal(other.snapshot(), world.snapshot()));
  EXPECT_EQ(other.snapshot().grasped, last.grasped);
}

TEST_F(WorldTest, RestoredWorldsWithDifferentHistoriesReplayIdentically) {
  // Two worlds of the same task with different pasts, restored to the same snapshot, must
  // continue bit-identically: nothing of a world's history may leak through restore (e.g. the
  // order in which ODE's space holds its geoms, which decides the order of contact rows).
  const TaskGenerator generator(config_.task, config_.world);
  for (int index = 0; index < 12; ++index) {
    const Task task = generator.generate(42, index);
    World source(task, config_.world);
    for (const Action& action : random_actions(4, 6 + index)) source.execute(action);
    const WorldSnapshot root = source.snapshot();
    const std::vector<Action> replay = random_actions(8, 100 + index);

    World fresh(task, config_.world);
    World busy(task, config_.world);
    for (const Action& action : random_actions(9, 200 + index)) busy.execute(action);
    fresh.restore(root);
    busy.restore(root);
    for (std::size_t i = 0; i < replay.size(); ++i) {
      fresh.execute(replay[i]);
      busy.execute(replay[i]);
      ASSERT_TRUE(bitwise_equal(fresh.snapshot(), busy.snapshot()))
          << "task " << index << " diverged at action " << i;
    }
  }
}

TEST_F(WorldTest, RestoreRejectsASnapshotOfAnotherTask) {
  World world(task_, config_.world);
  Task other = task_;
  other.objects.push_back(other.objects[0]);
  other.objects.back().x += 0.1;
  World bigger(other, config_.world);
  EXPECT_THROW(world.restore(bigger.snapshot()), std::invalid_argument);
}

TEST_F(WorldTest, WorldsSteppedInParallelThreadsMatchASingleThreadedRun) {
  const std::vector<Action> actions = random_actions(10, 5);
  World reference(task_, config_.world);
  for (const Action& action : actions) reference.execute(action);
  const WorldSnapshot expected = reference.snapshot();

  constexpr int kThreads = 4;
  std::vector<WorldSnapshot> results(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      World world(task_, config_.world);
      for (const Action& action : actions) world.execute(action);
      results[static_cast<std::size_t>(t)] = world.snapshot();
    });
  }
  for (auto& thread : threads) thread.join();
  for (int t = 0; t < kThreads; ++t)
    EXPECT_TRUE(bitwise_equal(results[static_cast<std::size_t>(t)], expected)) << "thread " << t;
}

TEST(WorldPhysics, PushingAnObjectMovesItAndOffTheEdgeDropsIt) {
  const SimConfig config;
  // Object 10 cm from the right edge (x = +0.3); gripper just behind it, jaw closed (a pusher).
  World world(single_object_task(0.18, 0.0, 0.06), config.world);
  world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
  EXPECT_FALSE(world.scene_state().gripper.grasped >= 0);
  const double x0 = world.scene_state().objects[0].x;
  push_along_x(world, 0.05);
  const double x1 = world.scene_state().objects[0].x;
  EXPECT_GT(x1, x0 + 0.02) << "a push must move the object";
  EXPECT_FALSE(world.is_dropped(0));
  EXPECT_EQ(judge(world, 1, config.reward), Outcome::kRunning);
  push_along_x(world, 0.2);
  world.step(50);
  EXPECT_TRUE(world.is_dropped(0));
  EXPECT_TRUE(world.scene_state().objects[0].dropped);
  EXPECT_EQ(judge(world, 3, config.reward), Outcome::kDropped);
}

TEST(WorldPhysics, ClosingOnAnObjectGraspsAndCarriesIt) {
  const SimConfig config;
  World world(single_object_task(0.0, 0.0, 0.0), config.world);  // object between the fingers
  const ActionResult closed = world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
  EXPECT_TRUE(closed.grasped);
  EXPECT_EQ(world.scene_state().gripper.grasped, 0);
  world.execute({0.1, 0.05, 0.3, JawCommand::kKeep});
  const SceneState held = world.scene_state();
  EXPECT_NEAR(held.objects[0].x, held.gripper.x, 0.01);
  EXPECT_NEAR(held.objects[0].y, held.gripper.y, 0.01);
  world.execute({0.0, 0.0, 0.0, JawCommand::kOpen});
  EXPECT_EQ(world.scene_state().gripper.grasped, -1);
  const SceneState released = world.scene_state();
  world.execute({-0.1, 0.0, 0.0, JawCommand::kKeep});
  EXPECT_NEAR(world.scene_state().objects[0].x, released.objects[0].x, 0.005)
      << "a released object stays when the gripper leaves";
  EXPECT_NEAR(world.scene_state().objects[0].z, 0.025, 0.003) << "released object back on table";
}

/// Drives `world` in follow mode along a straight line from the tool's pose to (x, y, yaw) at
/// `speed` m/s with `jaw`, then `hold_steps` more steps at the end (the virtual cell's use).
void follow_line(World& world, double x, double y, double yaw, double speed, JawCommand jaw,
                 int hold_steps) {
  const GripperState from = world.scene_state().gripper;
  const double step_s = world.config().step_s;
  const double distance = std::hypot(x - from.x, y - from.y);
  const int n = std::max(1, static_cast<int>(std::ceil(distance / speed / step_s)));
  const scene::PlanarPose rate{(x - from.x) / (n * step_s), (y - from.y) / (n * step_s),
                               (yaw - from.yaw) / (n * step_s)};
  for (int k = 1; k <= n; ++k) {
    const double f = static_cast<double>(k) / n;
    (void)world.follow(
        {from.x + f * (x - from.x), from.y + f * (y - from.y), from.yaw + f * (yaw - from.yaw)},
        rate, jaw, 1);
  }
  for (int k = 0; k < hold_steps; ++k) (void)world.follow({x, y, yaw}, {}, jaw, 1);
}

TEST(WorldFollow, TheToolTracksAnExternalReferenceAndPushes) {
  const SimConfig config;
  World world(single_object_task(0.1, 0.0, 0.1), config.world);  // tool at (0, 0)
  follow_line(world, 0.0, 0.1, 0.5, 0.1, JawCommand::kOpen, 20);
  GripperState g = world.scene_state().gripper;
  EXPECT_NEAR(g.x, 0.0, 0.003);
  EXPECT_NEAR(g.y, 0.1, 0.003);
  EXPECT_NEAR(g.yaw, 0.5, 0.02);
  EXPECT_NEAR(world.scene_state().objects[0].x, 0.1, 1e-3) << "nothing touched yet";
  // Back behind the object, jaw closed (a pusher), then push it 5 cm along +x.
  follow_line(world, 0.02, 0.0, 0.0, 0.1, JawCommand::kClose, 30);
  EXPECT_FALSE(world.jaw_moving());
  EXPECT_EQ(world.scene_state().gripper.grasped, -1) << "closed on nothing";
  follow_line(world, 0.12, 0.0, 0.0, 0.1, JawCommand::kClose, 30);
  EXPECT_GT(world.scene_state().objects[0].x, 0.13) << "the push moved the object";
  EXPECT_TRUE(world.objects_at_rest());
}

TEST(WorldFollow, AJawCloseSpanningCallsGraspsAndAnOpenReleases) {
  const SimConfig config;
  World world(single_object_task(0.0, 0.0, 0.0), config.world);  // object between the fingers
  FollowResult r = world.follow({0.0, 0.0, 0.0}, {}, JawCommand::kClose, 1);
  EXPECT_FALSE(r.grasped) << "one step does not close the jaw";
  EXPECT_TRUE(world.jaw_moving());
  bool grasped = false;
  for (int k = 0; k < 100 && world.jaw_moving(); ++k)
    grasped = world.follow({0.0, 0.0, 0.0}, {}, JawCommand::kClose, 1).grasped || grasped;
  EXPECT_TRUE(grasped);
  EXPECT_EQ(world.scene_state().gripper.grasped, 0);
  follow_line(world, 0.08, 0.05, 0.3, 0.1, JawCommand::kClose, 10);
  const SceneState held = world.scene_state();
  EXPECT_NEAR(held.objects[0].x, held.gripper.x, 0.01) << "carried";
  EXPECT_NEAR(held.objects[0].y, held.gripper.y, 0.01);
  r = world.follow({0.08, 0.05, 0.3}, {}, JawCommand::kOpen, 1);
  EXPECT_TRUE(r.released);
  EXPECT_EQ(world.scene_state().gripper.grasped, -1);
}

TEST(WorldPhysics, ClosingOnNothingGraspsNothing) {
  const SimConfig config;
  World world(single_object_task(0.1, 0.0, 0.2), config.world);
  const ActionResult closed = world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
  EXPECT_FALSE(closed.grasped);
  EXPECT_TRUE(world.scene_state().gripper.jaw_closed);
  EXPECT_NEAR(world.scene_state().gripper.jaw_gap, config.world.gripper.jaw_closed_gap, 1e-4);
}

TEST(WorldPhysics, GripperIsClampedToTheWorkspace) {
  const SimConfig config;
  World world(single_object_task(0.0, 0.0, 0.2), config.world);
  ActionResult r;
  for (int i = 0; i < 4; ++i) r = world.execute({-0.15, 0.0, 0.0, JawCommand::kKeep});
  EXPECT_TRUE(r.workspace_clamped);
  const double limit = config.world.table_size_x / 2.0 + config.world.gripper.workspace_margin;
  EXPECT_NEAR(world.scene_state().gripper.x, -limit, 1e-3);
}

/// A box of the given footprint and mass at (x, y).
ObjectSpec box_at(double x, double y, double size_x, double size_y, double mass) {
  ObjectSpec o;
  o.shape = ShapeKind::kBox;
  o.size_x = size_x;
  o.size_y = size_y;
  o.height = 0.05;
  o.mass_kg = mass;
  o.friction = 0.5;
  o.x = x;
  o.y = y;
  return o;
}

TEST(WorldPhysics, GraspNeedsBothFingersOnTheObjectAndMovesItOnlyByContact) {
  const SimConfig config;
  // Centred between the fingers: grasped, and the close moves it by less than 5 mm.
  {
    World world(single_object_task(0.0, 0.0, 0.0), config.world);
    const ActionResult closed = world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
    ASSERT_TRUE(closed.grasped);
    const SceneState s = world.scene_state();
    EXPECT_LT(std::hypot(s.objects[0].x, s.objects[0].y), 0.005);
    EXPECT_NEAR(s.gripper.jaw_gap, 0.04, 0.003) << "the fingers stop on the 4 cm box";
    EXPECT_NEAR(s.objects[0].z, 0.025, 0.002) << "a grasped object stays on the table";
  }
  // Only one finger can reach it (it sits beside the jaw, level with one finger): not grasped.
  {
    Task t = single_object_task(0.0, 0.0, 0.0);
    t.gripper_y = -0.055;  // the left finger (+y) of a jaw centred 5.5 cm below passes the box
    World world(t, config.world);
    const ActionResult closed = world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
    EXPECT_FALSE(closed.grasped);
    EXPECT_EQ(world.scene_state().gripper.grasped, -1);
  }
  // Wider than the open jaw: the fingers cannot get around it, so it can only be pushed.
  {
    Task t;
    t.objects.push_back(box_at(0.0, 0.0, 0.10, 0.10, 0.2));
    t.region_x = -0.2;
    t.region_y = -0.2;
    t.gripper_x = -0.2;
    World world(t, config.world);
    const ActionResult approach = world.execute({0.15, 0.0, 0.0, JawCommand::kKeep});
    EXPECT_FALSE(approach.grasped);
    const ActionResult closed = world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
    EXPECT_FALSE(closed.grasped);
  }
}

TEST(WorldPhysics, AJammedPushStallsInsteadOfTunnelling) {
  const SimConfig config;
  Task t;
  t.objects.push_back(box_at(0.0, 0.0, 0.04, 0.04, 0.1));
  // A 40 kg block right behind it: far more friction than the tool's force limit can overcome.
  t.objects.push_back(box_at(0.045, 0.0, 0.04, 0.2, 40.0));
  t.region_x = -0.2;
  t.region_y = -0.2;
  t.gripper_x = -0.08;
  World world(t, config.world);
  world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
  const ActionResult push = world.execute({0.15, 0.0, 0.0, JawCommand::kKeep});
  EXPECT_TRUE(push.stalled);
  const SceneState s = world.scene_state();
  // Tool face, object and block stay in order along x: nothing passed through anything.
  EXPECT_LT(s.gripper.x + config.world.gripper.finger_length / 2.0, s.objects[0].x - 0.019);
  EXPECT_LT(s.objects[0].x + 0.02, s.objects[1].x - 0.019);
  EXPECT_NEAR(s.objects[1].x, 0.045, 0.005) << "the block barely moves";
}

TEST(WorldPhysics, CarryingDragsTheObjectOnTheTable) {
  const SimConfig config;
  // A light object is carried; one whose table friction exceeds the tool's force limit is not.
  for (const double mass : {0.1, 3.0}) {
    Task t = single_object_task(0.0, 0.0, 0.0);
    t.objects[0].mass_kg = mass;
    World heavy(t, config.world);
    ASSERT_TRUE(heavy.execute({0.0, 0.0, 0.0, JawCommand::kClose}).grasped);
    const ActionResult carry = heavy.execute({0.1, 0.0, 0.0, JawCommand::kKeep});
    const SceneState s = heavy.scene_state();
    EXPECT_NEAR(s.objects[0].z, 0.025, 0.002);
    if (mass < 1.0) {
      EXPECT_FALSE(carry.stalled);
      EXPECT_NEAR(s.objects[0].x, 0.1, 0.01);
    } else {
      // mu * m * g = 0.5 * 3 * 9.81 = 14.7 N > push_force (8 N).
      EXPECT_TRUE(carry.stalled);
      EXPECT_LT(s.objects[0].x, 0.02);
    }
  }
}

TEST(WorldPhysics, ADropIsVisibleRightAfterThePushThatCausedIt) {
  const SimConfig config;
  World world(single_object_task(0.25, 0.0, 0.06), config.world);
  world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
  const ActionResult push = world.execute({0.15, 0.0, 0.0, JawCommand::kKeep});
  // No extra stepping: the action's own steps show the drop, and the settling stopped at once.
  EXPECT_TRUE(world.any_dropped());
  EXPECT_EQ(judge(world, 2, config.reward), Outcome::kDropped);
  const int motion_steps = static_cast<int>(
      std::ceil(0.15 / config.world.max_linear_speed / config.world.step_s - 1e-9));
  const int max_settle =
      static_cast<int>(std::ceil(config.world.settle_max_s / config.world.step_s));
  EXPECT_LT(push.steps, motion_steps + max_settle);
}

TEST(WorldPhysics, SnapshotOfAnObservedSceneReproducesIt) {
  const SimConfig config;
  const Task task = TaskGenerator(config.task, config.world).generate(5, 2);
  World world(task, config.world);
  world.execute({0.05, 0.02, 0.3, JawCommand::kKeep});
  world.execute({0.0, 0.0, 0.0, JawCommand::kClose});
  const SceneState observed = world.scene_state();
  World model(task, config.world);
  model.restore(World::snapshot_of_scene(task, config.world, observed));
  const SceneState rebuilt = model.scene_state();
  ASSERT_EQ(rebuilt.objects.size(), observed.objects.size());
  for (std::size_t i = 0; i < observed.objects.size(); ++i) {
    EXPECT_NEAR(rebuilt.objects[i].x, observed.objects[i].x, 1e-9);
    EXPECT_NEAR(rebuilt.objects[i].y, observed.objects[i].y, 1e-9);
    EXPECT_NEAR(std::remainder(rebuilt.objects[i].yaw - observed.objects[i].yaw, 2 * M_PI), 0.0,
                1e-9);
  }
  EXPECT_NEAR(rebuilt.gripper.x, observed.gripper.x, 1e-9);
  EXPECT_NEAR(rebuilt.gripper.yaw, observed.gripper.yaw, 1e-9);
  EXPECT_NEAR(rebuilt.gripper.jaw_gap, observed.gripper.jaw_gap, 1e-4);
  EXPECT_EQ(rebuilt.gripper.jaw_closed, observed.gripper.jaw_closed);
  EXPECT_EQ(rebuilt.gripper.grasped, observed.gripper.grasped);
  SceneState wrong = observed;
  wrong.objects.pop_back();
  EXPECT_THROW((void)World::snapshot_of_scene(task, config.world, wrong), std::invalid_argument);
}

TEST(RealToSim, ModelTaskTakesShapesAndPosesFromTheSceneAndMassesFromThePriors) {
  const SimConfig config;
  const Task task = TaskGenerator(config.task, config.world).generate(5, 3);
  World world(task, config.world);
  const SceneState scene = world.scene_state();
  std::vector<ObjectPrior> priors;
  for (std::size_t i = 0; i < scene.objects.size(); ++i)
    priors.push_back({0.1 + 0.01 * static_cast<double>(i), 0.4});
  const Task model = model_task_from_scene(scene, priors);
  ASSERT_EQ(model.objects.size(), task.objects.size());
  for (std::size_t i = 0; i < model.objects.size(); ++i) {
    EXPECT_EQ(model.objects[i].shape, task.objects[i].shape);
    EXPECT_DOUBLE_EQ(model.objects[i].size_x, task.objects[i].size_x);
    EXPECT_DOUBLE_EQ(model.objects[i].height, task.objects[i].height);
    EXPECT_DOUBLE_EQ(model.objects[i].x, scene.objects[i].x);
    EXPECT_DOUBLE_EQ(model.objects[i].mass_kg, priors[i].mass_kg);
    EXPECT_DOUBLE_EQ(model.objects[i].friction, 0.4);
  }
  EXPECT_DOUBLE_EQ(model.region_x, task.region_x);
  EXPECT_DOUBLE_EQ(model.region_radius, task.region_radius);
  priors.pop_back();
  EXPECT_THROW((void)model_task_from_scene(scene, priors), std::invalid_argument);
}

TEST(RealToSim, SameModelIgnoresPosesButNotObjectsOrRegion) {
  const SimConfig config;
  const Task task = TaskGenerator(config.task, config.world).generate(5, 4);
  Task moved = task;
  moved.objects[1].x += 0.05;
  moved.gripper_yaw += 1.0;
  EXPECT_TRUE(same_model(task, moved));
  Task heavier = task;
  heavier.objects[0].mass_kg *= 1.3;
  EXPECT_FALSE(same_model(task, heavier));
  Task elsewhere = task;
  elsewhere.region_x += 0.01;
  EXPECT_FALSE(same_model(task, elsewhere));
  Task fewer = task;
  fewer.objects.pop_back();
  EXPECT_FALSE(same_model(task, fewer));
}

TEST(Episode, SuccessWhenTheTargetReachesTheRegion) {
  SimConfig config;
  Task t = single_object_task(0.0, 0.0, 0.0);
  t.region_x = 0.1;
  t.region_y = 0.0;
  Episode episode(t, config, ActionSpaceKind::kContinuous);
  EXPECT_EQ(episode.step({0.0, 0.0, 0.0, JawCommand::kClose}).outcome, Outcome::kRunning);
  const StepResult last = episode.step({0.1, 0.0, 0.0, JawCommand::kKeep});
  EXPECT_EQ(last.outcome, Outcome::kSuccess);
  EXPECT_DOUBLE_EQ(last.reward, config.reward.success + config.reward.per_action);
  EXPECT_EQ(episode.actions_taken(), 2);
  EXPECT_THROW(episode.step({}), std::logic_error);
  EXPECT_DOUBLE_EQ(action_efficiency(1, 2), 0.5);
}

TEST(Episode, EndsInTimeoutAtTheActionLimit) {
  SimConfig config;
  Task t = single_object_task(0.1, 0.1, 0.2);
  Episode episode(t, config, ActionSpaceKind::kDiscrete);
  const Action turn = episode.action_space().primitive(8);
  int steps = 0;
  while (!episode.done()) {
    episode.step(turn);
    ++steps;
    ASSERT_LE(steps, 35);
  }
  EXPECT_EQ(steps, 35);
  EXPECT_EQ(episode.outcome(), Outcome::kTimeout);
  EXPECT_NEAR(episode.total_reward(), 35 * config.reward.per_action, 1e-12);

  config.reward.max_actions = 3;
  Episode short_episode(t, config, ActionSpaceKind::kDiscrete);
  for (int i = 0; i < 3; ++i) short_episode.step(turn);
  EXPECT_EQ(short_episode.outcome(), Outcome::kTimeout);
}

TEST(Episode, DropIsAFailureEvenWithTheTargetInTheRegion) {
  SimConfig config;
  Task t = single_object_task(0.0, 0.0, 0.3);
  t.region_x = 0.0;  // target starts in the region...
  t.region_y = 0.0;
  ObjectSpec clutter = t.objects[0];
  clutter.x = 0.31;  // ... but a clutter object stands past the edge and falls
  clutter.y = 0.2;
  t.objects.push_back(clutter);
  World world(t, config.world);
  world.step(60);
  EXPECT_TRUE(world.target_in_region());
  EXPECT_EQ(judge(world, 1, config.reward), Outcome::kDropped);
  EXPECT_DOUBLE_EQ(reward_for(Outcome::kDropped, config.reward),
                   config.reward.drop + config.reward.per_action);
}

}  // namespace
}  // namespace rhp::sim
