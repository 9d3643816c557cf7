#pragma once
// Configuration of the learned heuristic's training stages (torch-free): the RRT demonstrator
// (`rrt:`, rrt.h) and imitation learning (`imitation:`). The struct defaults are the embedded
// defaults; config/training.yaml spells them out, and load_training_config overrides them from
// YAML, validating every value (key, value, allowed range, line; unknown keys refused).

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

struct TrainingConfig {
  RrtConfig rrt;
  ImitationConfig imitation;
};

/// Throws std::invalid_argument naming the field if a value is out of range.
void validate(const ImitationConfig& config);

/// Reads sections `rrt` and `imitation` (both optional). Throws config::ConfigError.
TrainingConfig load_training_config(const config::Reader& root);
TrainingConfig load_training_config_file(const std::string& path);

}  // namespace rhp::heuristic
