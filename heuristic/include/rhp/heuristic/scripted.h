#pragma once
// The scripted heuristic: a hand-written policy and value that implement sim::Heuristic, so the
// planner, evaluation and demo run before anything is learned.
//
// Policy, with the jaw open: a target narrower than the open jaw is approached from the free side
// that lets the jaw close across its narrow side, grasped when it is between the fingers, and
// carried (dragged on the table) to the region centre; a target too wide for the jaw is pushed:
// line up behind it on the region's line, facing the region, and push it to the region centre.
// Local obstacle handling, no look-ahead: the gripper's moves circle around the target and around
// clutter on their way rather than sweep them, and when clutter stands on the target's straight
// way to the region the target first goes to a point beside the nearest such object (the side
// with more room), then on to the region. A non-target object held, or a jaw closed on nothing,
// is released. The
// nominal action gets noise: Gaussian on the continuous vector, a softmax over primitives' distance
// to the nominal action in the discrete space — so the policy is stochastic, with exact log-probs.
// Value: the discounted return of the estimated number of remaining actions, penalised for
// objects near the edges.

#include <array>

#include "rhp/sim/config.h"
#include "rhp/sim/heuristic.h"

namespace rhp::heuristic {

struct ScriptedConfig {
  /// Continuous space: the noise grows with the nominal move, so that fine corrections near the
  /// target stay fine: std-dev = base + share x |nominal component|. The share is the roll-outs'
  /// diversity: RHP keeps the best of N samples, the policy alone lives with each one.
  double translation_noise = 0.004;       ///< base std-dev of dx, dy (m)
  double translation_noise_share = 0.25;  ///< ... plus this share of the nominal translation
  double rotation_noise = 0.03;           ///< base std-dev of dyaw (rad)
  double rotation_noise_share = 0.25;     ///< ... plus this share of the nominal rotation
  /// std-dev of the jaw channel: with a nominal "keep" (0) the jaw changes by accident with
  /// probability 2 (1 - Phi(kJawDeadband / jaw_noise)), 0.6% at 0.12.
  double jaw_noise = 0.12;
  double discrete_temperature = 0.35;  ///< softmax temperature over primitive distances
  double approach_gap = 0.03;         ///< push: distance behind the target's edge to line up at (m)
  double pregrasp_gap = 0.05;         ///< grasp: distance before the target's edge to line up at
  double grasp_margin = 0.01;         ///< graspable: narrowest width <= open jaw - this (m)
  double grasp_slack_margin = 0.004;  ///< line up within the jaw's slack less this (m)
  double expected_progress = 0.1;     ///< metres per action, for the value estimate
  double edge_danger = 0.04;          ///< objects closer than this to an edge lower the value (m)
};

/// The nominal (noise-free) action of the scripted policy, in the given space's units: a raw
/// continuous vector (dx, dy, dyaw, jaw). Exposed for tests.
sim::ContinuousVector scripted_nominal_action(const sim::SceneState& state,
                                              const sim::ActionSpace& space,
                                              const ScriptedConfig& config);

/// Standard deviations of the continuous policy's Gaussian around `nominal` (dx, dy, dyaw, jaw).
std::array<double, 4> scripted_noise_sigma(const sim::ContinuousVector& nominal,
                                           const ScriptedConfig& config);

class ScriptedHeuristic final : public sim::Heuristic {
 public:
  ScriptedHeuristic(const sim::SimConfig& sim, const ScriptedConfig& config = {});
  std::string name() const override { return "scripted"; }
  void evaluate(const std::vector<const sim::SceneState*>& states, const sim::ActionSpace& space,
                const std::vector<sim::Rng*>& rngs,
                std::vector<sim::HeuristicOutput>& out) override;
  std::unique_ptr<sim::Heuristic> clone() const override;

  /// Value estimate of one state (reward units).
  [[nodiscard]] double value(const sim::SceneState& state) const;

 private:
  sim::PolicySample sample(const sim::SceneState& state, const sim::ActionSpace& space,
                           sim::Rng& rng) const;
  sim::SimConfig sim_;
  ScriptedConfig config_;
};

}  // namespace rhp::heuristic
