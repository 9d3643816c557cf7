#pragma once
// The shipped models of the learned heuristic: one per action space, trained by
// tools/train_models.sh and kept in heuristic/models/<space>.model. `--heuristic default` names
// the one of the running action space.

#include <string>

#include "rhp/sim/action.h"

namespace rhp::heuristic {

/// The name that selects the shipped model of the running action space (`--heuristic default`).
inline constexpr const char* kDefaultModelName = "default";

/// The directory of the shipped models: $RHP_MODEL_DIR when set and non-empty, else the source
/// tree's heuristic/models.
std::string default_model_dir();

/// The shipped model of `space`: default_model_dir() + "/continuous.model" or "/discrete.model".
/// Whether the file exists is not checked here (loading it reports that).
std::string default_model_path(sim::ActionSpaceKind space);

/// `choice` itself, or the shipped model of `space` when `choice` is kDefaultModelName.
std::string resolve_model_choice(const std::string& choice, sim::ActionSpaceKind space);

}  // namespace rhp::heuristic
