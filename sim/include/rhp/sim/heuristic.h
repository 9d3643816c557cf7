#pragma once
// The heuristic interface used by roll-outs, RHP and evaluation: a batch of scene states in,
// for each a sampled action (with its log-probability under the policy) and a value estimate out.
//
// Contract:
//  - `evaluate` is called with one Rng per state; each row's sample depends on its state, its Rng
//    and the heuristic's fixed settings. A heuristic computed in exact arithmetic (the scripted
//    one) never depends on the batch's size or order; a float network may differ in the last bits
//    between batch sizes, so it promises bit-identical results only for a fixed batch mode and
//    thread count (heuristic/learned/learned_heuristic.h states its contract).
//  - Implementations must be safe to call from one thread at a time; callers that evaluate from
//    several threads hold one Heuristic per thread or serialise (see `clone`).
//  - Values estimate the discounted return from the state under this policy, in reward units.

#include <memory>
#include <string>
#include <vector>

#include "rhp/sim/action.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/types.h"

namespace rhp::sim {

struct PolicySample {
  Action action;
  int primitive = -1;      ///< discrete space: the primitive's index; continuous: -1
  ContinuousVector raw{};  ///< continuous space: the sampled raw vector (before clipping)
  double log_prob = 0.0;   ///< log π(a|s) of the sample (density for continuous)
};

struct HeuristicOutput {
  PolicySample sample;
  double value = 0.0;
};

class Heuristic {
 public:
  virtual ~Heuristic() = default;
  [[nodiscard]] virtual std::string name() const = 0;
  /// Evaluates states[i] with rngs[i] into out[i]; out is resized to states.size().
  virtual void evaluate(const std::vector<const SceneState*>& states, const ActionSpace& space,
                        const std::vector<Rng*>& rngs, std::vector<HeuristicOutput>& out) = 0;
  /// An independent copy for use on another thread.
  [[nodiscard]] virtual std::unique_ptr<Heuristic> clone() const = 0;
};

}  // namespace rhp::sim
