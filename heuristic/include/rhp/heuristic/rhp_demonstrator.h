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
// What the teacher sees (RhpDemonstratorConfig::view):
//  - kExact, privileged: the task passed in is the world to run (e.g. the perturbed task of a
//    collection) and the planner starts from its exact state; its model is the executed world.
//  - kObserved, as the robot: the task passed in is the nominal one, the episode runs a perturbed
//    copy of it (sim.execution, drawn from the seed) and the planner starts from noisy observed
//    poses with nominal masses and frictions (real_to_sim.h), exactly as the student will. Its
//    choices are the ones that work without knowing the world exactly: a privileged teacher's
//    pushes can be bolder than a student that does not know the world may afford.
// Either way the recorded states are the executed world's exact states; imitation learning adds
// the observation noise the student meets on the robot.
//
// An episode counts as a demonstration only if it ends in success (no drop, within max_actions);
// the steps are what the episode executed, so they replay exactly in the task's World.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rhp/heuristic/rrt.h"
#include "rhp/sim/config.h"
#include "rhp/sim/heuristic.h"
#include "rhp/sim/types.h"

namespace rhp::heuristic {

enum class TeacherView { kExact, kObserved };
const char* to_string(TeacherView view);
/// "exact" or "observed"; throws std::invalid_argument otherwise.
TeacherView parse_teacher_view(const std::string& text);

struct RhpDemonstratorConfig {
  int rollouts = 16;  ///< N: roll-outs per decision
  int horizon = 4;    ///< H: actions per roll-out
  TeacherView view = TeacherView::kObserved;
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
  sim::Task executed_task;  ///< the World the episode ran (and its steps replay) in
};

/// Runs one episode of `task` in `space` (see the view above: kExact runs `task` itself, kObserved
/// a perturbed copy of it if sim.execution is perturbed), every action chosen by RHP with `config`
/// and the heuristic from `make_heuristic` (scripted if null), seeded by `seed`.
/// Throws std::invalid_argument for a configuration out of range.
RhpDemoResult demonstrate_by_rhp(const sim::Task& task, const sim::SimConfig& sim,
                                 sim::ActionSpaceKind space, const RhpDemonstratorConfig& config,
                                 std::uint64_t seed, const HeuristicFactory& make_heuristic = {});

/// The primitive whose action is `action` exactly, or -1 if none is (discrete spaces).
int primitive_of(const sim::ActionSpace& space, const sim::Action& action);

}  // namespace rhp::heuristic
