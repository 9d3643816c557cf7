#include "rhp/heuristic/training_config.h"

#include <stdexcept>

namespace rhp::heuristic {
namespace {

ImitationConfig load_imitation(const config::Reader& r) {
  r.reject_unknown_keys({"epochs", "batch", "lr", "weight_decay", "entropy_penalty", "value_weight",
                         "validation_share", "patience", "min_improvement", "observation_noise",
                         "gradient_clip_norm", "seed"});
  const ImitationConfig d;
  ImitationConfig c;
  c.epochs = r.integer("epochs", d.epochs, 1, 100000);
  c.batch = r.integer("batch", d.batch, 1, 65536);
  c.lr = r.number("lr", d.lr, 1e-8, 1.0);
  c.weight_decay = r.number("weight_decay", d.weight_decay, 0.0, 1.0);
  c.entropy_penalty = r.number("entropy_penalty", d.entropy_penalty, 0.0, 10.0);
  c.value_weight = r.number("value_weight", d.value_weight, 0.0, 100.0);
  c.validation_share = r.number("validation_share", d.validation_share, 0.0, 0.9);
  c.patience = r.integer("patience", d.patience, 1, 100000);
  c.min_improvement = r.number("min_improvement", d.min_improvement, 0.0, 1.0);
  c.observation_noise = r.boolean("observation_noise", d.observation_noise);
  c.gradient_clip_norm = r.number("gradient_clip_norm", d.gradient_clip_norm, 0.0, 1e6);
  c.seed = static_cast<std::uint64_t>(r.integer("seed", static_cast<int>(d.seed), 0, 1 << 30));
  return c;
}

}  // namespace

void validate(const ImitationConfig& c) {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("imitation: " + what);
  };
  require(c.epochs >= 1, "epochs must be >= 1");
  require(c.batch >= 1, "batch must be >= 1");
  require(c.lr > 0.0, "lr must be > 0");
  require(c.weight_decay >= 0.0, "weight_decay must be >= 0");
  require(c.entropy_penalty >= 0.0, "entropy_penalty must be >= 0");
  require(c.value_weight >= 0.0, "value_weight must be >= 0");
  require(c.validation_share >= 0.0 && c.validation_share < 1.0,
          "validation_share must be in [0, 1)");
  require(c.patience >= 1, "patience must be >= 1");
  require(c.min_improvement >= 0.0, "min_improvement must be >= 0");
  require(c.gradient_clip_norm >= 0.0, "gradient_clip_norm must be >= 0");
}

TrainingConfig load_training_config(const config::Reader& root) {
  root.reject_unknown_keys({"rrt", "imitation"});
  TrainingConfig c;
  c.rrt = load_rrt_config(root.optional_section("rrt"));
  c.imitation = load_imitation(root.optional_section("imitation"));
  return c;
}

TrainingConfig load_training_config_file(const std::string& path) {
  return load_training_config(config::Reader::load_file(path));
}

}  // namespace rhp::heuristic
