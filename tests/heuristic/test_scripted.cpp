#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "rhp/heuristic/scripted.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/task_generator.h"

namespace rhp::heuristic {
namespace {

using sim::ActionSpaceKind;
using sim::JawCommand;

sim::SceneState scene(double target_x, double target_y, double gripper_x, double gripper_y,
                      double gripper_yaw) {
  sim::SceneState s;
  sim::SceneObject target;
  target.size_x = target.size_y = 0.04;
  target.height = 0.05;
  target.x = target_x;
  target.y = target_y;
  target.is_target = true;
  s.objects.push_back(target);
  s.region_x = -0.2;
  s.region_y = 0.0;
  s.gripper.x = gripper_x;
  s.gripper.y = gripper_y;
  s.gripper.yaw = gripper_yaw;
  s.gripper.jaw_gap = 0.11;
  return s;
}

TEST(ScriptedPolicy, ClosesOnATargetBetweenTheFingersAndCarriesItToTheRegion) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  sim::SceneState s = scene(0.1, 0.0, 0.1, 0.0, 0.0);
  EXPECT_GT(scripted_nominal_action(s, *space, {})[3], sim::kJawDeadband);
  s.gripper.jaw_closed = true;
  s.gripper.grasped = 0;
  const sim::ContinuousVector carry = scripted_nominal_action(s, *space, {});
  EXPECT_LT(carry[0], -0.1) << "region is at -x: carry backwards in the gripper frame";
  EXPECT_NEAR(carry[1], 0.0, 1e-9);
}

TEST(ScriptedPolicy, ApproachesFromAFarPoseFacingTheTarget) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  // Gripper 25 cm left of the target facing +y: it must turn right (negative yaw) and move +x.
  const sim::SceneState s = scene(0.1, 0.0, -0.15, 0.0, M_PI / 2.0);
  const sim::ContinuousVector a = scripted_nominal_action(s, *space, {});
  EXPECT_LT(a[2], 0.0);
  EXPECT_LT(a[1], -0.05) << "world +x is the gripper's right (-y) when it faces +y";
  EXPECT_NEAR(a[3], 0.0, 1e-12) << "no jaw command while approaching";
}

TEST(ScriptedPolicy, DiscreteLogProbsAreANormalisedDistributionMatchingSampling) {
  const sim::SimConfig config;
  ScriptedHeuristic heuristic(config);
  const auto space = sim::make_action_space(ActionSpaceKind::kDiscrete, config.actions);
  const sim::SceneState s = scene(0.1, 0.0, -0.1, 0.02, 0.2);
  std::map<int, int> counts;
  std::map<int, double> probability;
  constexpr int kSamples = 20000;
  std::vector<sim::HeuristicOutput> out;
  sim::Rng rng(17);
  for (int i = 0; i < kSamples; ++i) {
    heuristic.evaluate({&s}, *space, {&rng}, out);
    ++counts[out[0].sample.primitive];
    probability[out[0].sample.primitive] = std::exp(out[0].sample.log_prob);
  }
  double total = 0.0;
  for (const auto& [primitive, p] : probability) {
    total += p;
    EXPECT_NEAR(static_cast<double>(counts[primitive]) / kSamples, p, 0.015) << primitive;
  }
  EXPECT_LE(total, 1.0 + 1e-9);
  EXPECT_GT(total, 0.97) << "the sampled primitives carry almost all the probability mass";
  int best = -1;
  for (const auto& [primitive, n] : counts)
    if (best < 0 || n > counts[best]) best = primitive;
  // The pre-grasp point is about 9 cm straight ahead: nearer the long step (10 cm) than the short.
  EXPECT_EQ(space->primitive_name(best), "forward-long") << "target is straight ahead";
}

/// Distance from (px, py) to the segment from (ax, ay) to (ax + dx, ay + dy).
double distance_to_move(double px, double py, double ax, double ay, double dx, double dy) {
  const double l2 = dx * dx + dy * dy;
  const double t = l2 > 0.0 ? std::clamp(((px - ax) * dx + (py - ay) * dy) / l2, 0.0, 1.0) : 0.0;
  return std::hypot(px - (ax + t * dx), py - (ay + t * dy));
}

/// A heavy box standing at (x, y).
sim::SceneObject clutter_box(double x, double y) {
  sim::SceneObject o;
  o.size_x = o.size_y = 0.04;
  o.height = 0.05;
  o.x = x;
  o.y = y;
  return o;
}

/// The world-frame translation of a nominal action taken from gripper yaw `yaw`.
std::array<double, 2> world_move(const sim::ContinuousVector& a, double yaw) {
  return {std::cos(yaw) * a[0] - std::sin(yaw) * a[1], std::sin(yaw) * a[0] + std::cos(yaw) * a[1]};
}

TEST(ScriptedPolicy, CarriesTheTargetPastABlockerOnTheWayNotThroughIt) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  sim::SceneState s = scene(0.1, 0.0, 0.1, 0.0, 0.0);
  s.gripper.jaw_closed = true;
  s.gripper.grasped = 0;
  // Without clutter: straight at the region (-0.2, 0).
  auto straight = world_move(scripted_nominal_action(s, *space, {}), 0.0);
  EXPECT_NEAR(straight[1], 0.0, 1e-9);
  // A box on the way, 3 mm off its line: the carry heads for a point beside it, on the side
  // away from it, and its sweep (target radius) stays clear of the box.
  s.objects.push_back(clutter_box(-0.05, 0.003));
  const auto around = world_move(scripted_nominal_action(s, *space, {}), 0.0);
  EXPECT_LT(around[1], -0.02) << "passes on the -y side, away from the box's offset";
  EXPECT_LT(around[0], -0.05) << "still towards the region";
  const double target_radius = std::hypot(0.04, 0.04) / 2.0;
  const double box_radius = target_radius;
  EXPECT_GT(distance_to_move(-0.05, 0.003, 0.1, 0.0, around[0], around[1]),
            target_radius + box_radius);
}

TEST(ScriptedPolicy, TravelGoesAroundClutterInsteadOfSweepingIt) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  // Gripper 28 cm in +y of the target, facing it: the way in runs down the y axis.
  sim::SceneState s = scene(0.1, 0.0, 0.1, 0.28, -M_PI / 2.0);
  s.jaw_open_gap = 0.08;
  s.finger_width = 0.012;
  s.finger_length = 0.06;
  const double jaw_radius = s.jaw_open_gap / 2.0 + s.finger_width;
  const auto free_move = world_move(scripted_nominal_action(s, *space, {}), s.gripper.yaw);
  // Without clutter the move sweeps the point (0.1, 0.19) ...
  ASSERT_LT(distance_to_move(0.1, 0.19, 0.1, 0.28, free_move[0], free_move[1]), 0.01);
  // ... with a box there, it keeps the open jaw off the box.
  s.objects.push_back(clutter_box(0.1, 0.19));
  const auto move = world_move(scripted_nominal_action(s, *space, {}), s.gripper.yaw);
  EXPECT_GT(distance_to_move(0.1, 0.19, 0.1, 0.28, move[0], move[1]),
            std::hypot(0.04, 0.04) / 2.0 + jaw_radius);
  EXPECT_GT(std::hypot(move[0], move[1]), 0.03) << "it still moves";
}

TEST(ScriptedPolicy, ContinuousLogProbIsTheGaussianDensityOfTheSample) {
  const sim::SimConfig config;
  ScriptedConfig sc;
  ScriptedHeuristic heuristic(config, sc);
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  const sim::SceneState s = scene(0.1, 0.0, -0.1, 0.0, 0.0);
  const sim::ContinuousVector mean = scripted_nominal_action(s, *space, sc);
  sim::Rng rng(3);
  std::vector<sim::HeuristicOutput> out;
  heuristic.evaluate({&s}, *space, {&rng}, out);
  const std::array<double, 4> sigma = scripted_noise_sigma(mean, sc);
  // The noise grows with the move: a 10 cm nominal step is noisier than a fine correction.
  EXPECT_GT(scripted_noise_sigma({0.1, 0.0, 0.0, 0.0}, sc)[0],
            scripted_noise_sigma({0.005, 0.0, 0.0, 0.0}, sc)[0] + 0.009);
  double expected = 0.0;
  for (std::size_t i = 0; i < 4; ++i) {
    const double z = (out[0].sample.raw[i] - mean[i]) / sigma[i];
    expected += -0.5 * z * z - std::log(sigma[i] * std::sqrt(2.0 * M_PI));
  }
  EXPECT_NEAR(out[0].sample.log_prob, expected, 1e-9);
  // Same Rng state, same sample: batching/ordering cannot change a row's result.
  sim::Rng a(9);
  sim::Rng b(9);
  sim::Rng c(1);
  std::vector<sim::HeuristicOutput> single;
  std::vector<sim::HeuristicOutput> batch;
  heuristic.evaluate({&s}, *space, {&a}, single);
  heuristic.evaluate({&s, &s}, *space, {&c, &b}, batch);
  EXPECT_EQ(single[0].sample.raw, batch[1].sample.raw);
}

TEST(ScriptedValue, PrefersStatesCloserToSuccessAndPenalisesEdgesAndDrops) {
  const sim::SimConfig config;
  const ScriptedHeuristic heuristic(config);
  const double far = heuristic.value(scene(0.2, 0.0, 0.1, 0.0, 0.0));
  const double near = heuristic.value(scene(0.0, 0.0, -0.05, 0.0, 0.0));
  const double solved = heuristic.value(scene(-0.2, 0.0, 0.1, 0.0, 0.0));
  EXPECT_LT(far, near);
  EXPECT_LT(near, solved);
  EXPECT_DOUBLE_EQ(solved, config.reward.success);
  sim::SceneState edge = scene(0.2, 0.0, 0.1, 0.0, 0.0);
  edge.objects[0].x = 0.29;
  EXPECT_LT(heuristic.value(edge), heuristic.value(scene(0.25, 0.0, 0.1, 0.0, 0.0)));
  sim::SceneState dropped = scene(0.2, 0.0, 0.1, 0.0, 0.0);
  dropped.objects[0].dropped = true;
  EXPECT_DOUBLE_EQ(heuristic.value(dropped), config.reward.drop);
}

TEST(ScriptedPolicy, SolvesLoneTargetsByGraspingOrPushingThem) {
  // Without clutter the policy alone solves nearly every hard-profile target, graspable and
  // push-only alike (measured 99.5% over 200 tasks), from noisy observations in the perturbed
  // world. Fixed seeds: the outcome is deterministic.
  sim::SimConfig config;
  config.task.min_clutter = 0;
  config.task.max_clutter = 0;
  const sim::TaskGenerator generator(config.task, config.world);
  ScriptedHeuristic heuristic(config);
  int successes = 0;
  int push_only = 0;
  constexpr int kTasks = 12;
  for (int i = 0; i < kTasks; ++i) {
    const sim::Task task = generator.generate(5, i);
    const sim::ObjectSpec& target = task.objects[0];
    const double narrowest = target.shape == sim::ShapeKind::kCylinder
                                 ? target.size_x
                                 : std::min(target.size_x, target.size_y);
    push_only += narrowest > config.world.gripper.jaw_open_gap ? 1 : 0;
    sim::Episode episode(task, config, ActionSpaceKind::kContinuous, static_cast<std::uint64_t>(i));
    sim::Rng rng = sim::Rng::derive(5, static_cast<std::uint64_t>(i));
    std::vector<sim::HeuristicOutput> out;
    while (!episode.done()) {
      const sim::Observation& seen = episode.observe();
      heuristic.evaluate({&seen.scene}, episode.action_space(), {&rng}, out);
      episode.step(out[0].sample.action);
    }
    successes += episode.outcome() == sim::Outcome::kSuccess ? 1 : 0;
  }
  EXPECT_GE(push_only, 2) << "the task set must hold targets that can only be pushed";
  EXPECT_GE(successes, kTasks - 1);
}

}  // namespace
}  // namespace rhp::heuristic
