#pragma once
// Configuration of the learned heuristic's training stages (torch-free): the RRT demonstrator
// (`rrt:`, rrt.h), imitation learning (`imitation:`) and reinforcement learning (`ppo:`, ppo.h).
// The struct defaults are the embedded defaults; config/training.yaml spells them out, and
// load_training_config overrides them from YAML, validating every value (key, value, allowed range,
// line; unknown keys refused).

#include <cstdint>
#include <string>

#include "rhp/config/reader.h"
#include "rhp/heuristic/rrt.h"

namespace rhp::heuristic {

/// Imitation learning (`rhp train il`): the policy head fits the demonstrated actions (negative
/// log-likelihood) with a penalty on high-entropy distributions, the value head the demonstrations'
/// discounted returns; both through the shared trunk.
struct ImitationConfig {
  int epochs = 40;   ///< at most this many passes over the training steps
  int batch = 64;    ///< steps per optimiser step
  double lr = 1e-3;  ///< Adam learning rate
  double weight_decay = 0.0;
  double entropy_penalty = 0.01;  ///< eta: loss += eta mean entropy
  double value_weight = 0.5;      ///< loss += value_weight mean squared value error
  /// Unsolved records that kept their steps (an RHP teacher's failed episodes) train the value
  /// only, each step weighted this much against a solved one's; 0 leaves them out entirely (as
  /// if they had not been recorded: not in the split, the normalisation or any loss).
  double failed_value_weight = 1.0;
  /// Share of the demonstrated tasks held out for validation (split by task, never by step).
  double validation_share = 0.2;
  /// Early stopping: stop after this many epochs without a validation loss below the best by
  /// more than min_improvement.
  int patience = 6;
  double min_improvement = 1e-4;
  /// Train on observations as the robot sees them: the recorded exact states get the execution
  /// section's pose noise (fresh every epoch; validation noise fixed per step) when the
  /// simulation config's execution is perturbed.
  bool observation_noise = true;
  double gradient_clip_norm = 5.0;  ///< 0: no clipping
  std::uint64_t seed = 1;           ///< weights, split, shuffling, noise
};

/// How PPO estimates the advantage of a transition.
enum class AdvantageEstimator {
  kOneStep,  ///< the paper's A = r + gamma v_old(s') - v_old(s)
  kGae,      ///< GAE(lambda) over each episode (lambda = 0 is the one-step advantage)
};
const char* to_string(AdvantageEstimator estimator);

/// Reinforcement learning (`rhp train ppo`, learned/ppo.h): an actor-critic with PPO's clipped
/// surrogate starting from the imitation model, with the paper's baseline update before each
/// optimisation. Rewards and the discount gamma are the simulation config's (`reward:`).
struct PpoConfig {
  int iterations = 40;  ///< collect-then-optimise rounds
  /// Episodes run with the current policy per iteration, each on a fresh training task (perturbed
  /// execution); their transitions are the batch B (M = their total action count).
  int episodes_per_iteration = 32;
  int epochs = 4;                ///< passes of the PPO optimisation (Eq. 1) over the batch
  int batch = 64;                ///< transitions per optimiser step
  double lr = 1e-4;              ///< Adam learning rate (both phases)
  double clip_epsilon = 0.2;     ///< epsilon of the clipped surrogate
  double value_weight = 0.5;     ///< beta: loss += beta mean squared one-step value error
  double entropy_bonus = 0.001;  ///< delta >= 0: loss -= delta mean entropy (more exploration)
  AdvantageEstimator advantage = AdvantageEstimator::kOneStep;
  double gae_lambda = 0.95;  ///< with advantage = gae
  /// Standardise the advantages of a batch to zero mean and unit deviation before the surrogate.
  bool normalise_advantages = true;
  /// The paper's contribution: before each optimisation, regress the value onto the collecting
  /// policy's one-step targets with zeta KL(pi_old || pi_theta) holding the policy (Eq. 2).
  /// false: the plain PPO baseline (the ablation).
  bool baseline_update = true;
  int baseline_epochs = 2;          ///< passes of the baseline update over the batch
  double baseline_kl_weight = 1;    ///< zeta
  double gradient_clip_norm = 1.0;  ///< 0: no clipping
  /// Held-out evaluation of the policy alone (no planner) every eval_every iterations (and after
  /// the last) on eval_tasks tasks of eval_task_seed, which training tasks never use.
  int eval_every = 1;
  int eval_tasks = 20;
  bool eval_greedy = true;              ///< evaluate the policy's mode (true) or samples of it
  std::uint64_t task_seed = 1001;       ///< training tasks: seed of the task generator
  std::uint64_t eval_task_seed = 7777;  ///< held-out tasks; must differ from task_seed
  std::uint64_t seed = 1;               ///< policy sampling, execution perturbations, shuffles
  int threads = 0;                      ///< roll-out and evaluation threads; 0: one per core
};

struct TrainingConfig {
  RrtConfig rrt;
  ImitationConfig imitation;
  PpoConfig ppo;
};

/// Throws std::invalid_argument naming the field if a value is out of range.
void validate(const ImitationConfig& config);
void validate(const PpoConfig& config);

/// Reads sections `rrt`, `imitation` and `ppo` (all optional). Throws config::ConfigError.
TrainingConfig load_training_config(const config::Reader& root);
TrainingConfig load_training_config_file(const std::string& path);

}  // namespace rhp::heuristic
