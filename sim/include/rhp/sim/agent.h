#pragma once
// An Agent chooses the next action of an episode from an Observation of it: the observed scene
// (with noise under perturbed execution), the model (object shapes with their prior masses and
// frictions) and the action count. Never the executed world itself: on the robot there is none to
// look at. Two kinds exist: the heuristic's policy alone (PolicyAgent, `--planner none`) and
// receding horizon planning (the planner, `--planner rhp`). Agents are used by one thread at a
// time.

#include <memory>
#include <string>

#include "rhp/sim/heuristic.h"
#include "rhp/sim/world.h"

namespace rhp::sim {

struct Observation {
  SceneState scene;             ///< what the agent sees
  const Task* model = nullptr;  ///< shapes and priors the planner builds its model from
  int actions_taken = 0;
  /// Exact execution only: the executed world's full state, which the planner may start from
  /// (its model is then the executed world). Null under perturbed execution.
  const WorldSnapshot* exact_state = nullptr;
};

struct Decision {
  Action action;
  double decision_ms = 0.0;  ///< wall time spent deciding
  int rollouts = 0;          ///< roll-outs simulated (0 for a policy-only agent)
  double score = 0.0;        ///< best roll-out score, or the value estimate
};

class Agent {
 public:
  virtual ~Agent() = default;
  [[nodiscard]] virtual std::string name() const = 0;
  /// Chooses the next action from `observation`. `decision_index` counts the episode's
  /// decisions (0-based) and with `seed` makes the choice reproducible.
  virtual Decision decide(const Observation& observation, const ActionSpace& space,
                          std::uint64_t seed, int decision_index) = 0;
};

/// Samples the heuristic's stochastic policy once per decision.
class PolicyAgent final : public Agent {
 public:
  explicit PolicyAgent(std::unique_ptr<Heuristic> heuristic);
  [[nodiscard]] std::string name() const override { return heuristic_->name() + "+policy"; }
  Decision decide(const Observation& observation, const ActionSpace& space, std::uint64_t seed,
                  int decision_index) override;

 private:
  std::unique_ptr<Heuristic> heuristic_;
  std::vector<HeuristicOutput> outputs_;
};

}  // namespace rhp::sim
