#pragma once
// A kinodynamic RRT in the physics simulator: the demonstrator of the learned heuristic's first
// training stage (imitation learning). Torch-free.
//
// Tree. Nodes are physics states (World snapshots, with their scene states); an edge is one action
// of the chosen action space propagated in ODE by World::execute from the parent's state. The root
// is the task's initial state. A node is added only if the action leaves every object on the table
// (no drop), still runs (no success yet, fewer than reward.max_actions actions from the root) and
// moved something (the tool or an object by more than min_state_change_m / min_state_change_rad).
//
// One expansion (until success, max_expansions propagations or time_limit_s of wall time):
//  - with probability goal_bias, a goal-directed step: the node to extend is the one with the
//    highest progress score (the scripted heuristic's value estimate, minus goal_revisit_penalty
//    for every goal-directed expansion it had already: stuck nodes give way), and the candidate
//    actions are goal_candidates samples of the scripted heuristic's stochastic policy there; the
//    child kept is the one of highest progress score;
//  - otherwise an exploring step: a random configuration (target centre uniform on the table,
//    tool pose uniform over the workspace) is drawn, the node nearest to it by the weighted
//    distance below is extended by random_candidates actions drawn uniformly from the action space
//    (vector components uniform within the bounds; primitives uniformly), and the child kept is
//    the one nearest to the sample.
// Weighted configuration distance: target_weight |target - target'| + tool_weight |tool - tool'|
// + yaw_weight_m_per_rad |wrap(yaw - yaw')| (metres).
//
// Cheap geometric pre-checks reject a candidate before the propagation (counted in RrtStats): a jaw
// command that would not change the jaw (open when open, close when closed) with no motion; a tool
// target outside the workspace (World would clamp it: not the action asked for); a held object
// carried to a centre off the table; an object on the tool's straight sweep that a push along it
// would leave with its centre off the table.
//
// A solution is accepted only after a replay: its actions run in a fresh World of the task from
// the start, one after another as an episode would; the replay must end in success with no drop
// (restoring snapshots may change the last bits of a state, so the tree's own states are not
// proof). The demonstration holds the replay's states. A replay that fails is counted and the
// search goes on from the tree.
//
// Determinism: for the same task, configs and seed, a search that ends by success or by the
// expansion limit gives the same result on every run and thread (sim::Rng streams, dWorldStep);
// the wall-time limit depends on the machine.

#include <cstdint>
#include <string>
#include <vector>

#include "rhp/config/reader.h"
#include "rhp/heuristic/scripted.h"
#include "rhp/sim/action.h"
#include "rhp/sim/config.h"
#include "rhp/sim/types.h"

namespace rhp::heuristic {

struct RrtConfig {
  int max_expansions = 1500;   ///< propagated actions (World::execute calls) per search
  double time_limit_s = 60.0;  ///< wall time per search (s); the search stops after the action
  double goal_bias = 0.6;      ///< probability of a goal-directed expansion
  int goal_candidates = 3;     ///< scripted-policy samples per goal-directed expansion
  int random_candidates = 2;   ///< uniform actions per exploring expansion
  /// Progress score lost per earlier goal-directed expansion of the same node (reward units).
  double goal_revisit_penalty = 0.03;
  double target_weight = 1.0;          ///< weighted distance: target centre (m per m)
  double tool_weight = 0.3;            ///< ... tool position (m per m)
  double yaw_weight_m_per_rad = 0.02;  ///< ... tool yaw (m per rad)
  double min_state_change_m = 0.002;   ///< a child must move the tool or an object this far ...
  double min_state_change_rad = 0.02;  ///< ... or turn the tool or an object this much
  double sample_edge_margin_m = 0.05;  ///< sampled target centres stay this far inside the edges
  double edge_check_margin_m = 0.0;    ///< pre-checks: "off the table" this far inside the edge
};

/// Reads an `rrt:` mapping (all keys optional; defaults above); every value range-checked, unknown
/// keys refused. Throws config::ConfigError naming file, key, value and the allowed range.
RrtConfig load_rrt_config(const config::Reader& section);

/// Counters of one search, for reports and tests.
struct RrtStats {
  int expansions = 0;          ///< propagations (World::execute calls in the tree)
  int iterations = 0;          ///< expansion attempts (goal-directed and exploring)
  int goal_iterations = 0;     ///< ... of which goal-directed
  int nodes = 0;               ///< tree size, root included
  int prechecks_rejected = 0;  ///< candidates refused before propagation
  int drops_pruned = 0;        ///< propagations that dropped an object
  int unchanged_pruned = 0;    ///< propagations that moved nothing (min_state_change)
  int timeouts_pruned = 0;     ///< propagations that reached max_actions without success
  int replays_failed = 0;      ///< tree solutions whose replay from the start did not succeed
  double wall_s = 0.0;
  bool hit_expansion_limit = false;
  bool hit_time_limit = false;
};

/// One step of a demonstration: the state the action was taken in, the action, its reward.
struct DemoStep {
  sim::SceneState state;  ///< exact scene state before the action
  sim::Action action;     ///< as executed (within the action space)
  /// Discrete: the primitive's index; continuous: -1.
  int primitive = -1;
  /// Continuous: the action as a vector within the bounds (dx, dy, dyaw, jaw; jaw -1 open, 0
  /// keep, +1 close); discrete: the primitive's action in the same form.
  sim::ContinuousVector vector{};
  double reward = 0.0;
  /// Discounted return from this step to the demonstration's end: r_t + gamma G_{t+1}.
  double return_to_go = 0.0;
};

struct RrtResult {
  bool solved = false;
  std::vector<DemoStep> steps;  ///< root to goal (empty unless solved)
  sim::SceneState final_state;  ///< the replay's state after the last action (solved only)
  RrtStats stats;
};

/// The action as a vector (dx, dy, dyaw, jaw code -1 / 0 / +1).
sim::ContinuousVector action_vector(const sim::Action& action);

/// Fills every step's return_to_go from the rewards: G_t = r_t + discount G_{t+1}.
void fill_returns_to_go(std::vector<DemoStep>& steps, double discount);

/// Why a candidate action is refused before propagation, or nullptr if it passes. `scene` is the
/// node's exact state. Exposed for tests.
const char* precheck_action(const sim::SceneState& scene, const sim::Action& action,
                            const sim::WorldConfig& world, const RrtConfig& config);

/// Searches for a solution of `task` (run in a World of `sim.world`) in `space` with `config`;
/// the scripted heuristic `scripted` guides the goal-directed steps. Throws std::invalid_argument
/// for a configuration out of range (validate).
RrtResult solve_rrt(const sim::Task& task, const sim::SimConfig& sim, sim::ActionSpaceKind space,
                    const RrtConfig& config, std::uint64_t seed,
                    const ScriptedConfig& scripted = {});

/// Throws std::invalid_argument naming the field if a value is out of range.
void validate(const RrtConfig& config);

}  // namespace rhp::heuristic
