#pragma once
// Reinforcement learning of the learned heuristic (torch-free header; the trainer runs on
// libtorch): the paper's actor-critic with PPO's clipped surrogate, started from the imitation
// model, with the baseline update before each optimisation (DESIGN.md section 1, Eq. 1 and 2).
//
// One iteration:
//  1. Roll-outs. episodes_per_iteration episodes on fresh training tasks (task_seed, indices
//     (iteration - 1) * episodes_per_iteration + [0, episodes_per_iteration)), each run to its end
//     by the current policy's samples in the perturbed execution world (sim::Episode: perturbed
//     masses and frictions, noisy observations; the policy sees what the robot would see). Worker
//     threads, one per core by default, each with its own copy of the network.
//  2. theta_old = theta. Transitions <s, a, r, s'> of all episodes form the batch B.
//     Rewards are the simulation config's (`reward:`): success (+1) and a drop (-1) end the
//     episode and are terminal (no value beyond them); every action costs per_action (-0.01);
//     running out of actions (max_actions) ends the episode without being terminal: the last
//     transition bootstraps from v(s') like any other, because the time limit is not part of the
//     state the network sees.
//  3. The baseline update (PpoConfig::baseline_update): baseline_epochs passes of
//     L_base = mean[(r + gamma v_old(s') - v(s))^2] + zeta KL(pi_old(.|s) || pi_theta(.|s)),
//     so that the value head learns the value of the policy that collected B while the KL term
//     keeps that policy where it was. The advantages and value targets of step 4 then use the
//     updated baseline v_b: A = r + gamma v_b(s') - v_b(s) (the paper's one-step advantage, or
//     GAE(lambda) over each episode). Without the update (the ablation), v_b = v_old: the baseline
//     values the policy before pi_old, one step behind.
//  4. epochs passes of Eq. 1 over B in shuffled mini-batches: the clipped surrogate with
//     rho = pi_theta(a|s) / pi_old(a|s) (pi_old: the collecting policy), beta (r + gamma v_b(s') -
//     v(s))^2, minus delta times the entropy (a bonus: subtracted from the minimised loss).
//  5. Held-out evaluation every eval_every iterations (and after the last one): the policy alone
//     (its mode with eval_greedy) on eval_tasks tasks of eval_task_seed, which training never
//     uses; the same tasks every time, so the success rates over training compare.
// Continuous actions are learned in the policy's normalised units (model_info.h); the sample
// before clipping to the action space is the action whose probability the ratio compares.
//
// Files in the output directory (ppo_files): the model after the latest iteration with its
// optimiser state and the history (the checkpoint, written after every iteration through
// temporary files renamed into place), and the model of the best held-out success rate. With
// `resume`, training continues after the checkpoint's iteration; the iteration's tasks and seeds
// depend only on the configuration and the iteration number, so a resumed run draws what an
// uninterrupted one would. A checkpoint of another configuration identity (seeds, batch size,
// action space, baseline update, advantage estimator, held-out evaluation) is refused, and so is
// one whose files disagree on the iteration (a run stopped while writing them).
//
// Memory: one iteration's batch (at most episodes_per_iteration * max_actions transitions and
// their rendered states) plus one mini-batch's autograd graph; nothing grows with the iterations
// except the history.
//
// Processes (PpoRun::partition, e.g. `mpirun -np K rhp train ppo`): every iteration the primary
// (part 0) sends the current weights to the others, process k runs the iteration's episodes at
// positions p with p % K == k, the primary gathers them back into task order and alone optimises,
// evaluates and writes the files. The batch is the one process's, so is every figure but the
// times. The other processes return from train_ppo, with an empty history, once the primary is
// done.
//
// Threads: libtorch's intra-op thread count is process-global (learned_heuristic.h). train_ppo
// sets it to 1 while roll-out workers run (one network per worker) and to optimiser_threads
// while it optimises, and leaves it at optimiser_threads.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rhp/heuristic/training_config.h"
#include "rhp/sim/config.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/heuristic.h"

namespace rhp::heuristic {

/// One episode run by a policy. With recording: states[t] is the observation the policy acted
/// on at step t (t < actions_taken) and states[actions_taken] the observation after the last
/// action (the s' of the last transition); actions[t] the sample in normalised units
/// (continuous; before clipping) and primitives[t] its index (discrete, else -1).
struct PolicyEpisode {
  int task_index = 0;
  int objects = 0;
  sim::Outcome outcome = sim::Outcome::kRunning;
  int actions_taken = 0;
  double total_reward = 0.0;
  std::vector<sim::SceneState> states;
  std::vector<sim::ContinuousVector> actions;
  std::vector<int> primitives;
  std::vector<double> rewards;
};

/// Which episodes run_policy_episodes runs and how.
struct PolicyRunOptions {
  sim::SimConfig sim;
  sim::ActionSpaceKind space = sim::ActionSpaceKind::kContinuous;
  std::uint64_t task_seed = 1;  ///< tasks: TaskGenerator::generate(task_seed, first_task + k)
  int first_task = 0;
  int tasks = 1;
  /// Streams of the execution perturbation and the policy's samples, per task index.
  std::uint64_t seed = 1;
  bool record = true;  ///< keep states, actions and rewards (roll-outs) or only the outcome
  int threads = 0;     ///< 0: one per core
  /// Only the episodes k with k % parts == part (one process's share of a shared run).
  int part = 0;
  int parts = 1;
};

/// Runs options.tasks episodes with `policy`'s samples (one sample per decision; one clone of
/// `policy` per worker thread), or their share k % parts == part. Episode k uses task
/// first_task + k; results in task order.
/// Deterministic for a fixed policy, options and inference thread count whatever `threads` is.
std::vector<PolicyEpisode> run_policy_episodes(const sim::Heuristic& policy,
                                               const PolicyRunOptions& options);

/// The paper's metrics over episodes run by a policy alone.
struct PolicyEvaluation {
  int tasks = 0;
  int successes = 0;
  int drops = 0;
  int timeouts = 0;
  double success_rate = 0.0;
  double mean_actions = 0.0;            ///< over all episodes
  double action_efficiency_mean = 0.0;  ///< objects / actions over successes; 0 if none
  double mean_return = 0.0;             ///< undiscounted total reward per episode
};
PolicyEvaluation summarise_policy_episodes(const std::vector<PolicyEpisode>& episodes);

/// The transitions of recorded episodes laid end to end, in episode and time order: the inputs
/// of the one-step advantage and GAE (losses.h). terminal: success or drop (no value beyond);
/// segment_end: the episode's last transition (terminal or out of actions).
struct TransitionFlags {
  std::vector<double> reward;
  std::vector<bool> terminal;
  std::vector<bool> segment_end;
};
TransitionFlags transition_flags(const std::vector<PolicyEpisode>& episodes);

/// One iteration's record (the CSV row). Losses and values in reward units. The history starts
/// with iteration 0: the held-out evaluation of the initial (imitation) model, nothing else.
struct PpoIteration {
  int iteration = 0;  ///< 1-based; 0: the initial model
  int episodes = 0;
  int transitions = 0;
  double rollout_success_rate = 0.0;  ///< of the sampled training episodes
  double rollout_drop_rate = 0.0;
  double rollout_mean_return = 0.0;  ///< undiscounted total reward per training episode
  double rollout_mean_actions = 0.0;
  /// Baseline: MSE of v to the collecting policy's one-step targets before and after the
  /// baseline update, and KL(pi_old || pi) after it (0 and before = after without the update).
  double baseline_value_before = 0.0;
  double baseline_value_after = 0.0;
  double baseline_kl = 0.0;
  double surrogate = 0.0;  ///< means over the PPO phase's mini-batches
  double value_loss = 0.0;
  double entropy = 0.0;
  double advantage_mean = 0.0;  ///< before normalisation
  double advantage_std = 0.0;
  /// After the PPO phase, over the batch: KL(pi_old || pi_theta) and the share of clipped ratios.
  double kl = 0.0;
  double clip_fraction = 0.0;
  bool evaluated = false;
  double eval_success_rate = 0.0;  ///< held-out tasks, policy alone
  double eval_mean_actions = 0.0;
  double eval_action_efficiency = 0.0;
  double eval_mean_return = 0.0;
  double rollout_s = 0.0;
  double optimise_s = 0.0;
  double eval_s = 0.0;
  double seconds = 0.0;  ///< wall time of the iteration
};

/// The files of a training run in `out_dir`.
struct PpoFiles {
  std::string last_model;  ///< after the latest iteration (the checkpoint's weights)
  std::string optimiser;   ///< the checkpoint's Adam state
  std::string state;       ///< the checkpoint's JSON: iteration, identity, history
  std::string best_model;  ///< the best held-out success rate so far (earliest on ties)
};
PpoFiles ppo_files(const std::string& out_dir);

/// This process's place among the processes sharing a training run (see above). The default is
/// one process alone.
struct PpoPartition {
  int part = 0;   ///< this process, 0 .. parts - 1; 0 is the primary
  int parts = 1;  ///< processes sharing the run
  /// Collective (parts > 1): returns the primary's `message` on every process.
  std::function<std::string(const std::string& message)> broadcast;
  /// Collective (parts > 1): the primary receives every process's episodes in part order, the
  /// others an empty vector.
  std::function<std::vector<std::vector<PolicyEpisode>>(const std::vector<PolicyEpisode>&)>
      gather_episodes;
};

struct PpoRun {
  std::string init_model;  ///< the imitation model file to start from (ignored when resuming)
  std::string out_dir;
  bool resume = false;
  int optimiser_threads = 0;  ///< libtorch threads while optimising; 0: one per core
  /// Recorded in the models' metadata (ModelInfo::training) beside the hyper-parameters.
  std::map<std::string, std::string> training_info;
  /// Once, before any roll-out: the first iteration this call runs (1, or the one after the
  /// checkpoint's) and the iteration limit.
  std::function<void(int first_iteration, int iterations)> on_start;
  /// After every iteration (the whole history so far, the iteration limit).
  std::function<void(const std::vector<PpoIteration>&, int iterations)> on_iteration;
  /// Within an iteration: phase ("roll-outs", "baseline", "ppo", "eval"), its steps done, total.
  std::function<void(const std::string& phase, int done, int total)> on_progress;
  /// Sharing the roll-outs with other processes; the callbacks above run on the primary only.
  PpoPartition partition;
};

struct PpoResult {
  std::vector<PpoIteration> history;
  bool resumed = false;
  int best_iteration = 0;  ///< 0: the initial model was never beaten (or never evaluated)
  double best_success_rate = -1.0;
  double wall_s = 0.0;
  PpoFiles files;
};

/// Trains from run.init_model (or the checkpoint in run.out_dir with run.resume) for
/// config.iterations iterations in total. Throws std::invalid_argument for a config out of
/// range or a checkpoint of another identity, ModelFileError / ModelMismatchError for a model
/// file that cannot be used with `sim`.
PpoResult train_ppo(const sim::SimConfig& sim, const PpoConfig& config, const PpoRun& run);

}  // namespace rhp::heuristic
