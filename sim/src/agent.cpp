#include "rhp/sim/agent.h"

#include <chrono>

namespace rhp::sim {

PolicyAgent::PolicyAgent(std::unique_ptr<Heuristic> heuristic) : heuristic_(std::move(heuristic)) {}

Decision PolicyAgent::decide(const Observation& observation, const ActionSpace& space,
                             std::uint64_t seed, int decision_index) {
  const auto start = std::chrono::steady_clock::now();
  Rng rng = Rng::derive(seed, static_cast<std::uint64_t>(decision_index));
  std::vector<const SceneState*> states = {&observation.scene};
  std::vector<Rng*> rngs = {&rng};
  heuristic_->evaluate(states, space, rngs, outputs_);
  Decision d;
  d.action = outputs_[0].sample.action;
  d.score = outputs_[0].value;
  d.decision_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return d;
}

}  // namespace rhp::sim
