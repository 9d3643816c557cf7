// Look-ahead must matter: a constructed scene on which the scripted policy alone mostly drops an
// object off the edge and RHP with the same heuristic does not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "rhp/heuristic/scripted.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/planner.h"

namespace rhp::sim {
namespace {

ObjectSpec object(ShapeKind shape, double x, double y, double size_x, double size_y, double mass) {
  ObjectSpec o;
  o.shape = shape;
  o.size_x = size_x;
  o.size_y = size_y;
  o.height = 0.05;
  o.mass_kg = mass;
  o.friction = 0.5;
  o.x = x;
  o.y = y;
  return o;
}

/// A 10 cm box (too wide for the jaw: it can only be pushed) below the region, whose centre lies
/// 10 cm from the +y edge; inside the region, beyond its centre, a cylinder, and beyond that a
/// small cylinder 1 cm from the edge. Nothing stands on the way to the region centre, so the
/// policy's clutter handling sees nothing to avoid; but a box pushed all the way to the centre
/// shoves the first cylinder into the second, which goes over the edge. Stopping as soon as the
/// box's centre is inside the region, short of the cylinder, succeeds.
Task shove_off_the_edge_task() {
  Task t;
  t.objects.push_back(object(ShapeKind::kBox, 0.0, -0.08, 0.10, 0.10, 0.2));
  t.objects.push_back(object(ShapeKind::kCylinder, 0.0, 0.23, 0.05, 0.05, 0.3));
  t.objects.push_back(object(ShapeKind::kCylinder, 0.0, 0.27, 0.04, 0.04, 0.2));
  t.region_x = 0.0;
  t.region_y = 0.20;
  t.region_radius = 0.05;
  t.gripper_x = 0.0;
  t.gripper_y = -0.22;
  t.gripper_yaw = M_PI / 2.0;
  return t;
}

Outcome run(Agent& agent, const Task& task, const SimConfig& config, std::uint64_t seed) {
  Episode episode(task, config, ActionSpaceKind::kContinuous, seed);
  while (!episode.done()) {
    const Decision d =
        agent.decide(episode.observe(), episode.action_space(), seed, episode.actions_taken());
    episode.step(d.action);
  }
  return episode.outcome();
}

TEST(LookAhead, RhpAvoidsTheDropThatTheGreedyPolicyCauses) {
  SimConfig config;
  config.execution.mode = ExecutionMode::kExact;  // deterministic: the model is the world
  const Task task = shove_off_the_edge_task();
  int policy_successes = 0;
  int policy_drops = 0;
  int rhp_successes = 0;
  constexpr int kSeeds = 6;
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    PolicyAgent policy(std::make_unique<heuristic::ScriptedHeuristic>(config));
    const Outcome alone = run(policy, task, config, seed);
    policy_successes += alone == Outcome::kSuccess;
    policy_drops += alone == Outcome::kDropped;
    RhpAgent rhp(std::make_unique<heuristic::ScriptedHeuristic>(config), config, PlannerOptions{},
                 0.0);
    rhp_successes += run(rhp, task, config, seed) == Outcome::kSuccess;
  }
  // Measured: the policy alone drops an object in 5 of the 6 episodes, RHP (N = 8, H = 4)
  // succeeds in all 6.
  std::printf("policy: %d successes, %d drops; RHP: %d successes of %d\n", policy_successes,
              policy_drops, rhp_successes, kSeeds);
  EXPECT_GE(policy_drops, 2);
  EXPECT_GE(rhp_successes, kSeeds - 1);
  EXPECT_GE(rhp_successes, policy_successes + 2);
}

}  // namespace
}  // namespace rhp::sim
