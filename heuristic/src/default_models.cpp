#include "rhp/heuristic/default_models.h"

#include <cstdlib>

namespace rhp::heuristic {

std::string default_model_dir() {
  if (const char* env = std::getenv("RHP_MODEL_DIR"); env != nullptr && *env != '\0') return env;
  return RHP_MODEL_DIR;
}

std::string default_model_path(sim::ActionSpaceKind space) {
  return default_model_dir() + "/" + sim::to_string(space) + ".model";
}

std::string resolve_model_choice(const std::string& choice, sim::ActionSpaceKind space) {
  return choice == kDefaultModelName ? default_model_path(space) : choice;
}

}  // namespace rhp::heuristic
