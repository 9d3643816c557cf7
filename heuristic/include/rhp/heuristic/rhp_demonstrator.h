#pragma once
// A second demonstrator for imitation learning: receding horizon planning itself (expert
// iteration). Torch-free.
//
// The RRT (rrt.h) is the paper's demonstrator: its paths reach the goal, but they mix
// goal-directed and random exploring actions, and a policy that imitates them proposes poor
// roll-outs inside RHP. This demonstrator instead runs whole episodes with RHP (N roll-outs of H
// actions, count-limited, so deterministic) guided by a heuristic — the scripted one, or a learned
// one from an earlier round — and records the actions RHP chose. A policy fitted to them learns
// the search's choices, which are better than the heuristic's own samples (policy improvement by
// search); repeated with the new policy as the guide, that is expert iteration.
//
// The teacher is privileged: it plans from the executed world's exact state (the task passed in is
// the world to run, e.g. the perturbed task of a collection), not from noisy observations. The
// student learns from the recorded states with the observation noise imitation learning adds, as
// it will meet them on the robot.
//
// An episode counts as a demonstration only if it ends in success (no drop, within max_actions);
// the steps are what the episode executed, so they replay exactly in the task's World.

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "rhp/heuristic/rrt.h"
#include "rhp/sim/config.h"
#include "rhp/sim/heuristic.h"
#include "rhp/sim/types.h"

namespace rhp::heuristic {

struct RhpDemonstratorConfig {
  int rollouts = 16;  ///< N: roll-outs per decision
  int horizon = 4;    ///< H: actions per roll-out
};

/// Throws std::invalid_argument naming the field if a value is out of range (rollouts 1..256,
/// horizon 1..35).
void validate(const RhpDemonstratorConfig& config);

/// Makes the heuristic that guides the demonstrator (one per worker thread). Null: scripted.
using HeuristicFactory = std::function<std::unique_ptr<sim::Heuristic>()>;

struct RhpDemoResult {
  bool solved = false;
  sim::Outcome outcome = sim::Outcome::kRunning;  ///< how the episode ended
  std::vector<DemoStep> steps;                    ///< every executed action (also when unsolved)
  sim::SceneState final_state;                    ///< the state after the last action
  int rollouts = 0;                               ///< roll-outs simulated over the episode
  double wall_s = 0.0;
};

/// Runs one episode of `task` (executed exactly as given) in `space`, every action chosen by RHP
/// with `config` and the heuristic from `make_heuristic` (scripted if null), seeded by `seed`.
/// Throws std::invalid_argument for a configuration out of range.
RhpDemoResult demonstrate_by_rhp(const sim::Task& task, const sim::SimConfig& sim,
                                 sim::ActionSpaceKind space, const RhpDemonstratorConfig& config,
                                 std::uint64_t seed, const HeuristicFactory& make_heuristic = {});

/// The primitive whose action is `action` exactly, or -1 if none is (discrete spaces).
int primitive_of(const sim::ActionSpace& space, const sim::Action& action);

}  // namespace rhp::heuristic
