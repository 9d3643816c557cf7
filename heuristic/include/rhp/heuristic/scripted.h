#pragma once
// The scripted heuristic: a hand-written policy and value that implement sim::Heuristic, so the
// planner, evaluation and demo run before anything is learned.
//
// Policy: get behind the target on the line from the region through the target, with the jaw open
// and facing the region; advance until the target is between the fingers; close (grasp); carry
// the target to the region. A non-target object between the fingers is released. The nominal
// action gets noise: Gaussian on the continuous vector, a softmax over primitives' distance to
// the nominal action in the discrete space — so the policy is stochastic, with exact log-probs.
// Value: the discounted return of the estimated number of remaining actions, penalised for
// objects near the edges.

#include "rhp/sim/config.h"
#include "rhp/sim/heuristic.h"

namespace rhp::heuristic {

struct ScriptedConfig {
  double translation_noise = 0.015;    ///< std-dev of dx, dy noise (m), continuous space
  double rotation_noise = 0.08;        ///< std-dev of dyaw noise (rad)
  double jaw_noise = 0.25;             ///< std-dev of the jaw channel
  double discrete_temperature = 0.35;  ///< softmax temperature over primitive distances
  double approach_gap = 0.05;          ///< distance behind the target's edge to line up at (m)
  double expected_progress = 0.1;      ///< metres per action, for the value estimate
  double edge_danger = 0.04;           ///< objects closer than this to an edge lower the value (m)
};

/// The nominal (noise-free) action of the scripted policy, in the given space's units: a raw
/// continuous vector (dx, dy, dyaw, jaw). Exposed for tests.
sim::ContinuousVector scripted_nominal_action(const sim::SceneState& state,
                                              const sim::ActionSpace& space,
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
