#pragma once
// Imitation learning on RRT demonstrations (torch-free header; the trainer runs on libtorch).
//
// Data. Every step of every solved demonstration is one example: the scene state before the
// action (rendered to the network's image and state features), the demonstrated action and the
// discounted return-to-go. Continuous targets are the action vector in the policy's normalised
// units (model_info.h: the action limits map to [-1, 1]); discrete targets the primitive index.
// The split into training and validation is by task (a task's steps never straddle it), drawn
// from `seed`. Under perturbed execution (and ImitationConfig::observation_noise) the states get
// the execution section's observation noise, drawn afresh every epoch for training and once per
// step for validation, so that the network learns from what the robot will see.
//
// Loss (losses.h, imitation_loss): -mean log pi(a_demo | s) + eta mean entropy + value_weight
// mean (v(s) - G)^2. Adam, mini-batches of `batch` examples in a shuffled order per epoch.
// Feature normalisation is measured on the training states and stored in the model.
//
// Early stopping and files. After every epoch the validation loss (the training loss if there is
// no validation set) is compared with the best so far: a better one (by min_improvement) saves
// the model to `model_path` (model_file.h, with the metadata: action space, image, normalisation,
// training configuration, source revision); `patience` epochs without one stop training. A
// checkpoint — the current model (`checkpoint_path`), the optimiser's state
// (`checkpoint_path + ".optim"`) and the history (`checkpoint_path + ".json"`) — is written after
// every epoch; with `resume`, training continues from it (refused if its demonstrations differ).
// Determinism: for the same demonstrations, config and thread count the run is repeatable
// (sim::Rng for the split, shuffles, noise and initial weights). The records are put in
// (task seed, task index) order first, so the order of files and directories does not matter.

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "rhp/heuristic/demo_file.h"
#include "rhp/heuristic/learned/image.h"
#include "rhp/heuristic/learned/model_info.h"
#include "rhp/heuristic/training_config.h"
#include "rhp/sim/config.h"

namespace rhp::heuristic {

struct ImitationEpoch {
  int epoch = 0;            ///< 1-based
  double train_loss = 0.0;  ///< means over the epoch's batches (weights change during the epoch)
  double train_nll = 0.0;
  double train_entropy = 0.0;
  double train_value = 0.0;
  double val_loss = 0.0;  ///< after the epoch; 0 without a validation set
  double val_nll = 0.0;
  double val_entropy = 0.0;
  double val_value = 0.0;
  double seconds = 0.0;  ///< wall time of the epoch
  bool best = false;     ///< this epoch's model was saved as the best
};

struct ImitationRun {
  std::string model_path;       ///< where the best model goes
  std::string checkpoint_path;  ///< empty: model_path + ".ckpt"
  bool resume = false;
  ImageSpec image;
  NetworkConfig network;
  /// Recorded in the model's metadata (ModelInfo::training) beside the hyper-parameters.
  std::map<std::string, std::string> training_info;
  /// After every epoch (the whole history so far, the epoch limit).
  std::function<void(const std::vector<ImitationEpoch>&, int epochs)> on_epoch;
  /// After every optimiser step: batches done in this epoch, batches per epoch.
  std::function<void(int batch, int batches)> on_batch;
};

struct ImitationResult {
  std::vector<ImitationEpoch> history;
  int best_epoch = 0;
  double best_loss = 0.0;  ///< the selection loss (validation, or training without validation)
  bool early_stopped = false;
  bool resumed = false;
  int train_tasks = 0;
  int val_tasks = 0;
  int train_steps = 0;
  int val_steps = 0;
  double wall_s = 0.0;
};

/// Trains a new model (or resumes a checkpoint) on the solved demonstrations in `demos`, which
/// must all be of `space`; unsolved records that hold steps (failed teacher episodes) train the
/// value head only (loss::imitation_loss's value-only rows). Throws std::invalid_argument if there
/// is nothing to train on or the config is out of range, ModelFileError if a file cannot be written
/// or read.
ImitationResult train_imitation(const std::vector<Demonstration>& demos, const sim::SimConfig& sim,
                                sim::ActionSpaceKind space, const ImitationConfig& config,
                                const ImitationRun& run);

}  // namespace rhp::heuristic
