#include "rhp/heuristic/training_config.h"

#include <stdexcept>

namespace rhp::heuristic {
namespace {

ImitationConfig load_imitation(const config::Reader& r) {
  r.reject_unknown_keys({"epochs", "batch", "lr", "weight_decay", "entropy_penalty", "value_weight",
                         "validation_share", "patience", "min_improvement", "observation_noise",
                         "gradient_clip_norm", "seed", "failed_value_weight"});
  const ImitationConfig d;
  ImitationConfig c;
  c.epochs = r.integer("epochs", d.epochs, 1, 100000);
  c.batch = r.integer("batch", d.batch, 1, 65536);
  c.lr = r.number("lr", d.lr, 1e-8, 1.0);
  c.weight_decay = r.number("weight_decay", d.weight_decay, 0.0, 1.0);
  c.entropy_penalty = r.number("entropy_penalty", d.entropy_penalty, 0.0, 10.0);
  c.value_weight = r.number("value_weight", d.value_weight, 0.0, 100.0);
  c.failed_value_weight = r.number("failed_value_weight", d.failed_value_weight, 0.0, 100.0);
  c.validation_share = r.number("validation_share", d.validation_share, 0.0, 0.9);
  c.patience = r.integer("patience", d.patience, 1, 100000);
  c.min_improvement = r.number("min_improvement", d.min_improvement, 0.0, 1.0);
  c.observation_noise = r.boolean("observation_noise", d.observation_noise);
  c.gradient_clip_norm = r.number("gradient_clip_norm", d.gradient_clip_norm, 0.0, 1e6);
  c.seed = static_cast<std::uint64_t>(r.integer("seed", static_cast<int>(d.seed), 0, 1 << 30));
  return c;
}

PpoConfig load_ppo(const config::Reader& r) {
  r.reject_unknown_keys({"iterations",
                         "episodes_per_iteration",
                         "epochs",
                         "batch",
                         "lr",
                         "clip_epsilon",
                         "value_weight",
                         "entropy_bonus",
                         "advantage",
                         "gae_lambda",
                         "normalise_advantages",
                         "baseline_update",
                         "baseline_epochs",
                         "baseline_kl_weight",
                         "gradient_clip_norm",
                         "eval_every",
                         "eval_tasks",
                         "eval_greedy",
                         "task_seed",
                         "eval_task_seed",
                         "seed",
                         "threads"});
  const PpoConfig d;
  PpoConfig c;
  c.iterations = r.integer("iterations", d.iterations, 1, 100000);
  c.episodes_per_iteration =
      r.integer("episodes_per_iteration", d.episodes_per_iteration, 1, 100000);
  c.epochs = r.integer("epochs", d.epochs, 1, 1000);
  c.batch = r.integer("batch", d.batch, 1, 65536);
  c.lr = r.number("lr", d.lr, 1e-8, 1.0);
  c.clip_epsilon = r.number("clip_epsilon", d.clip_epsilon, 0.01, 0.9);
  c.value_weight = r.number("value_weight", d.value_weight, 0.0, 100.0);
  c.entropy_bonus = r.number("entropy_bonus", d.entropy_bonus, 0.0, 10.0);
  c.advantage = r.choice("advantage", to_string(d.advantage), {"one_step", "gae"}) == "gae"
                    ? AdvantageEstimator::kGae
                    : AdvantageEstimator::kOneStep;
  c.gae_lambda = r.number("gae_lambda", d.gae_lambda, 0.0, 1.0);
  c.normalise_advantages = r.boolean("normalise_advantages", d.normalise_advantages);
  c.baseline_update = r.boolean("baseline_update", d.baseline_update);
  c.baseline_epochs = r.integer("baseline_epochs", d.baseline_epochs, 1, 1000);
  c.baseline_kl_weight = r.number("baseline_kl_weight", d.baseline_kl_weight, 0.0, 1e6);
  c.gradient_clip_norm = r.number("gradient_clip_norm", d.gradient_clip_norm, 0.0, 1e6);
  c.eval_every = r.integer("eval_every", d.eval_every, 1, 100000);
  c.eval_tasks = r.integer("eval_tasks", d.eval_tasks, 1, 100000);
  c.eval_greedy = r.boolean("eval_greedy", d.eval_greedy);
  c.task_seed =
      static_cast<std::uint64_t>(r.integer("task_seed", static_cast<int>(d.task_seed), 0, 1 << 30));
  c.eval_task_seed = static_cast<std::uint64_t>(
      r.integer("eval_task_seed", static_cast<int>(d.eval_task_seed), 0, 1 << 30));
  if (c.eval_task_seed == c.task_seed)
    throw r.error("eval_task_seed", std::to_string(c.eval_task_seed) +
                                        " equals task_seed: held-out tasks must come from "
                                        "another seed than the training tasks");
  c.seed = static_cast<std::uint64_t>(r.integer("seed", static_cast<int>(d.seed), 0, 1 << 30));
  c.threads = r.integer("threads", d.threads, 0, 256);
  return c;
}

}  // namespace

const char* to_string(AdvantageEstimator estimator) {
  return estimator == AdvantageEstimator::kGae ? "gae" : "one_step";
}

void validate(const PpoConfig& c) {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("ppo: " + what);
  };
  require(c.iterations >= 1, "iterations must be >= 1");
  require(c.episodes_per_iteration >= 1, "episodes_per_iteration must be >= 1");
  require(c.epochs >= 1, "epochs must be >= 1");
  require(c.batch >= 1, "batch must be >= 1");
  require(c.lr > 0.0, "lr must be > 0");
  require(c.clip_epsilon > 0.0 && c.clip_epsilon < 1.0, "clip_epsilon must be in (0, 1)");
  require(c.value_weight >= 0.0, "value_weight must be >= 0");
  require(c.entropy_bonus >= 0.0, "entropy_bonus must be >= 0");
  require(c.gae_lambda >= 0.0 && c.gae_lambda <= 1.0, "gae_lambda must be in [0, 1]");
  require(c.baseline_epochs >= 1, "baseline_epochs must be >= 1");
  require(c.baseline_kl_weight >= 0.0, "baseline_kl_weight must be >= 0");
  require(c.gradient_clip_norm >= 0.0, "gradient_clip_norm must be >= 0");
  require(c.eval_every >= 1, "eval_every must be >= 1");
  require(c.eval_tasks >= 1, "eval_tasks must be >= 1");
  require(c.eval_task_seed != c.task_seed, "eval_task_seed must differ from task_seed");
  require(c.threads >= 0, "threads must be >= 0");
}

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
  require(c.failed_value_weight >= 0.0 && c.failed_value_weight <= 100.0,
          "failed_value_weight " + std::to_string(c.failed_value_weight) + " must be in [0, 100]");
  require(c.validation_share >= 0.0 && c.validation_share < 1.0,
          "validation_share must be in [0, 1)");
  require(c.patience >= 1, "patience must be >= 1");
  require(c.min_improvement >= 0.0, "min_improvement must be >= 0");
  require(c.gradient_clip_norm >= 0.0, "gradient_clip_norm must be >= 0");
}

TrainingConfig load_training_config(const config::Reader& root) {
  root.reject_unknown_keys({"rrt", "imitation", "ppo"});
  TrainingConfig c;
  c.rrt = load_rrt_config(root.optional_section("rrt"));
  c.imitation = load_imitation(root.optional_section("imitation"));
  c.ppo = load_ppo(root.optional_section("ppo"));
  return c;
}

TrainingConfig load_training_config_file(const std::string& path) {
  return load_training_config(config::Reader::load_file(path));
}

}  // namespace rhp::heuristic
