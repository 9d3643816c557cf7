#include "rhp/heuristic/learned/imitation.h"

#include <ATen/core/grad_mode.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>
#include <torch/serialize.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "rhp/heuristic/learned/inference.h"
#include "rhp/heuristic/learned/losses.h"
#include "rhp/heuristic/learned/model_file.h"
#include "rhp/sim/execution.h"
#include "rhp/sim/task_generator.h"
#include "training_support.h"

namespace rhp::heuristic {
namespace {

using training::now_s;
using training::number_text;
using training::shuffle;
using training::write_text_atomically;

// Streams of a training run, apart from each other.
constexpr std::uint64_t kSplitStream = 1;
constexpr std::uint64_t kShuffleStream = 2;
constexpr std::uint64_t kTrainNoiseStream = 3;
constexpr std::uint64_t kValidationNoiseStream = 4;

/// One demonstrated step.
struct Example {
  const sim::SceneState* state = nullptr;
  sim::ContinuousVector vector{};
  int primitive = -1;
  double return_to_go = 0.0;
  bool imitate = true;  ///< false: a failed episode's step, for the value only
};

nlohmann::json epoch_json(const ImitationEpoch& e) {
  return {{"epoch", e.epoch},
          {"train_loss", e.train_loss},
          {"train_nll", e.train_nll},
          {"train_entropy", e.train_entropy},
          {"train_value", e.train_value},
          {"val_loss", e.val_loss},
          {"val_nll", e.val_nll},
          {"val_entropy", e.val_entropy},
          {"val_value", e.val_value},
          {"seconds", e.seconds},
          {"best", e.best}};
}

ImitationEpoch epoch_from_json(const nlohmann::json& j) {
  ImitationEpoch e;
  e.epoch = j.at("epoch").get<int>();
  e.train_loss = j.at("train_loss").get<double>();
  e.train_nll = j.at("train_nll").get<double>();
  e.train_entropy = j.at("train_entropy").get<double>();
  e.train_value = j.at("train_value").get<double>();
  e.val_loss = j.at("val_loss").get<double>();
  e.val_nll = j.at("val_nll").get<double>();
  e.val_entropy = j.at("val_entropy").get<double>();
  e.val_value = j.at("val_value").get<double>();
  e.seconds = j.at("seconds").get<double>();
  e.best = j.at("best").get<bool>();
  return e;
}

/// Sums of the loss parts over batches: the value and total weighted by rows, the policy's
/// parts by imitated rows (a value-only row has no policy loss).
struct LossSums {
  double total = 0.0;
  double nll = 0.0;
  double entropy = 0.0;
  double value = 0.0;
  double rows = 0.0;
  double imitated_rows = 0.0;
  void add(const loss::ImitationLoss& l, std::size_t n, std::size_t imitated) {
    const auto w = static_cast<double>(n);
    const auto wi = static_cast<double>(imitated);
    total += w * l.total.item<double>();
    nll += wi * l.nll.item<double>();
    entropy += wi * l.entropy.item<double>();
    value += w * l.value.item<double>();
    rows += w;
    imitated_rows += wi;
  }
  [[nodiscard]] double mean_nll() const { return imitated_rows > 0 ? nll / imitated_rows : 0.0; }
  [[nodiscard]] double mean_entropy() const {
    return imitated_rows > 0 ? entropy / imitated_rows : 0.0;
  }
};

}  // namespace

ImitationResult train_imitation(const std::vector<Demonstration>& demos, const sim::SimConfig& sim,
                                sim::ActionSpaceKind kind, const ImitationConfig& config,
                                const ImitationRun& run) {
  validate(config);
  if (run.model_path.empty()) throw std::invalid_argument("imitation: no model path");
  const double start = now_s();
  const std::unique_ptr<sim::ActionSpace> space = sim::make_action_space(kind, sim.actions);
  const bool continuous = kind == sim::ActionSpaceKind::kContinuous;

  // ---- Examples and the split by task ----
  // Solved demonstrations teach the policy and the value; unsolved ones that kept their steps
  // (an RHP teacher's failed episodes, collect.h) teach the value only: what a drop or a
  // timeout is worth, which successes alone never show.
  std::vector<const Demonstration*> used;
  std::size_t failed_with_steps = 0;
  for (const Demonstration& d : demos) {
    if (d.steps.empty() || (!d.solved && config.failed_value_weight == 0.0)) continue;
    for (const DemoStep& s : d.steps) {
      if (continuous ? s.primitive != -1
                     : (s.primitive < 0 || s.primitive >= space->primitive_count()))
        throw std::invalid_argument("imitation: task " + std::to_string(d.task_index) +
                                    " holds an action of another action space than " +
                                    sim::to_string(kind));
    }
    used.push_back(&d);
    if (!d.solved) ++failed_with_steps;
  }
  if (used.size() == failed_with_steps)
    throw std::invalid_argument("imitation: no solved demonstrations to learn from");
  // A canonical order before the split's shuffle: the model depends on which records are given,
  // not on how they were spread over files and directories.
  std::stable_sort(used.begin(), used.end(), [](const Demonstration* a, const Demonstration* b) {
    return a->task_seed != b->task_seed ? a->task_seed < b->task_seed
                                        : a->task_index < b->task_index;
  });
  sim::Rng split_rng = sim::Rng::derive(config.seed, kSplitStream);
  shuffle(used, split_rng);
  std::size_t val_tasks = 0;
  if (config.validation_share > 0.0 && used.size() >= 2) {
    val_tasks = static_cast<std::size_t>(std::lround(config.validation_share * used.size()));
    val_tasks = std::clamp<std::size_t>(val_tasks, 1, used.size() - 1);
  }
  const sim::ContinuousVector lo = space->lower_bound();
  const sim::ContinuousVector hi = space->upper_bound();
  std::vector<Example> train;
  std::vector<Example> val;
  for (std::size_t t = 0; t < used.size(); ++t) {
    for (const DemoStep& s : used[t]->steps) {
      Example e;
      e.state = &s.state;
      e.primitive = s.primitive;
      e.return_to_go = s.return_to_go;
      e.imitate = used[t]->solved;
      for (std::size_t d = 0; d < 4; ++d) {
        const double centre = 0.5 * (lo[d] + hi[d]);
        const double half = 0.5 * (hi[d] - lo[d]);
        e.vector[d] = std::clamp((s.vector[d] - centre) / half, -1.0, 1.0);
      }
      (t < val_tasks ? val : train).push_back(e);
    }
  }

  // ---- The model: metadata, normalisation measured on the training states ----
  ModelInfo info = make_model_info(*space, run.image, run.network);
  {
    const int f = state_feature_count();
    std::vector<double> sum(static_cast<std::size_t>(f), 0.0);
    std::vector<double> sum_sq(static_cast<std::size_t>(f), 0.0);
    std::vector<float> row(static_cast<std::size_t>(f));
    for (const Example& e : train) {
      state_features(*e.state, info.image, row.data());
      for (std::size_t k = 0; k < row.size(); ++k) {
        const auto v = static_cast<double>(row[k]);
        sum[k] += v;
        sum_sq[k] += v * v;
      }
    }
    const auto n = static_cast<double>(train.size());
    info.normalisation.feature_mean.resize(row.size());
    info.normalisation.feature_std.resize(row.size());
    for (std::size_t k = 0; k < row.size(); ++k) {
      const double mean = sum[k] / n;
      const double var = std::max(0.0, sum_sq[k] / n - mean * mean);
      info.normalisation.feature_mean[k] = mean;
      // A feature constant over the demonstrations (e.g. a jaw never closed) keeps unit scale.
      info.normalisation.feature_std[k] = std::sqrt(var) > 1e-6 ? std::sqrt(var) : 1.0;
    }
  }
  info.training = run.training_info;
  info.training["stage"] = "imitation";
  info.training["epochs"] = std::to_string(config.epochs);
  info.training["batch"] = std::to_string(config.batch);
  info.training["lr"] = number_text(config.lr);
  info.training["weight_decay"] = number_text(config.weight_decay);
  info.training["entropy_penalty"] = number_text(config.entropy_penalty);
  info.training["value_weight"] = number_text(config.value_weight);
  info.training["failed_value_weight"] = number_text(config.failed_value_weight);
  info.training["validation_share"] = number_text(config.validation_share);
  info.training["patience"] = std::to_string(config.patience);
  info.training["observation_noise"] = config.observation_noise ? "true" : "false";
  info.training["seed"] = std::to_string(config.seed);
  info.training["train_tasks"] = std::to_string(used.size() - val_tasks);
  info.training["value_only_tasks"] = std::to_string(failed_with_steps);
  info.training["val_tasks"] = std::to_string(val_tasks);
  info.training["train_steps"] = std::to_string(train.size());
  info.training["val_steps"] = std::to_string(val.size());

  ImitationResult result;
  result.train_tasks = static_cast<int>(used.size() - val_tasks);
  result.val_tasks = static_cast<int>(val_tasks);
  result.train_steps = static_cast<int>(train.size());
  result.val_steps = static_cast<int>(val.size());

  const std::string checkpoint =
      run.checkpoint_path.empty() ? run.model_path + ".ckpt" : run.checkpoint_path;
  const std::string optimiser_path = checkpoint + ".optim";
  const std::string state_path = checkpoint + ".json";
  Model model = make_model(info, config.seed);
  model.net->train();
  torch::optim::Adam optimiser(
      model.net->parameters(),
      torch::optim::AdamOptions(config.lr).weight_decay(config.weight_decay));
  int first_epoch = 1;
  double best_loss = std::numeric_limits<double>::infinity();
  int best_epoch = 0;
  int since_best = 0;
  if (run.resume && std::filesystem::exists(state_path)) {
    nlohmann::json state;
    try {
      std::ifstream in(state_path);
      state = nlohmann::json::parse(in);
    } catch (const std::exception& e) {
      throw ModelFileError("checkpoint '" + state_path + "': " + e.what());
    }
    if (state.value("train_steps", -1) != result.train_steps ||
        state.value("val_steps", -1) != result.val_steps)
      throw std::invalid_argument(
          "imitation: checkpoint '" + state_path + "' was trained on " +
          std::to_string(state.value("train_steps", -1)) + " + " +
          std::to_string(state.value("val_steps", -1)) + " steps, these demonstrations hold " +
          std::to_string(result.train_steps) + " + " + std::to_string(result.val_steps));
    Model loaded = load_model(checkpoint, requirements_for(*space, run.image));
    {
      at::NoGradGuard no_grad;
      const auto source = loaded.net->named_parameters();
      for (auto& item : model.net->named_parameters()) item.value().copy_(source[item.key()]);
    }
    torch::load(optimiser, optimiser_path);
    for (const nlohmann::json& e : state.at("history"))
      result.history.push_back(epoch_from_json(e));
    first_epoch = state.at("epoch").get<int>() + 1;
    best_loss = state.at("best_loss").get<double>();
    best_epoch = state.at("best_epoch").get<int>();
    since_best = state.at("since_best").get<int>();
    result.resumed = true;
  }

  // Validation states: with noise drawn once, so that epochs compare on the same inputs.
  const bool noisy =
      config.observation_noise && sim.execution.mode == sim::ExecutionMode::kPerturbed;
  std::vector<sim::SceneState> val_states(val.size());
  {
    sim::Rng noise = sim::Rng::derive(config.seed, kValidationNoiseStream);
    for (std::size_t i = 0; i < val.size(); ++i) {
      if (noisy) {
        sim::observe_scene(*val[i].state, sim.execution, noise, val_states[i]);
      } else {
        val_states[i] = *val[i].state;
      }
    }
  }

  loss::ImitationCoefficients coefficients;
  coefficients.entropy_penalty = config.entropy_penalty;
  coefficients.value_weight = config.value_weight;
  coefficients.value_only_weight = config.failed_value_weight;
  EncodedBatch encoded;
  std::vector<const sim::SceneState*> pointers;
  std::vector<sim::SceneState> scratch;
  // Loss of `rows` examples whose (possibly noisy) states are `states`.
  auto imitated = [](const std::vector<const Example*>& rows) {
    return static_cast<std::size_t>(
        std::count_if(rows.begin(), rows.end(), [](const Example* e) { return e->imitate; }));
  };
  auto batch_loss = [&](const std::vector<const Example*>& rows,
                        const std::vector<const sim::SceneState*>& states) {
    encode_states(states, model.info, encoded);
    torch::Tensor actions;
    const auto n = static_cast<std::int64_t>(rows.size());
    if (continuous) {
      actions = torch::empty({n, 4}, torch::kFloat32);
      float* a = actions.data_ptr<float>();
      for (std::size_t i = 0; i < rows.size(); ++i)
        for (std::size_t d = 0; d < 4; ++d) a[i * 4 + d] = static_cast<float>(rows[i]->vector[d]);
    } else {
      actions = torch::empty({n}, torch::kLong);
      std::int64_t* a = actions.data_ptr<std::int64_t>();
      for (std::size_t i = 0; i < rows.size(); ++i) a[i] = rows[i]->primitive;
    }
    torch::Tensor returns = torch::empty({n}, torch::kFloat32);
    torch::Tensor imitate = torch::empty({n}, torch::kFloat32);
    float* g = returns.data_ptr<float>();
    float* m = imitate.data_ptr<float>();
    for (std::size_t i = 0; i < rows.size(); ++i) {
      g[i] = static_cast<float>(rows[i]->return_to_go);
      m[i] = rows[i]->imitate ? 1.0F : 0.0F;
    }
    const NetworkOutput out = model.net->forward(encoded.images, encoded.features);
    return loss::imitation_loss(out.policy.log_prob(actions), out.policy.entropy(), out.value,
                                returns, coefficients, imitate);
  };

  const auto batch = static_cast<std::size_t>(config.batch);
  const int batches = static_cast<int>((train.size() + batch - 1) / batch);
  for (int epoch = first_epoch; epoch <= config.epochs; ++epoch) {
    if (since_best >= config.patience) break;
    const double epoch_start = now_s();
    std::vector<std::size_t> order(train.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    sim::Rng shuffle_rng = sim::Rng::derive(
        config.seed, kShuffleStream * 1000003ULL + static_cast<std::uint64_t>(epoch));
    shuffle(order, shuffle_rng);
    sim::Rng noise = sim::Rng::derive(
        config.seed, kTrainNoiseStream * 1000003ULL + static_cast<std::uint64_t>(epoch));
    LossSums train_sums;
    std::vector<const Example*> rows;
    for (int b = 0; b < batches; ++b) {
      const std::size_t begin = static_cast<std::size_t>(b) * batch;
      const std::size_t end = std::min(train.size(), begin + batch);
      rows.clear();
      pointers.clear();
      scratch.resize(end - begin);
      for (std::size_t i = begin; i < end; ++i) {
        const Example& e = train[order[i]];
        rows.push_back(&e);
        if (noisy) {
          sim::observe_scene(*e.state, sim.execution, noise, scratch[i - begin]);
          pointers.push_back(&scratch[i - begin]);
        } else {
          pointers.push_back(e.state);
        }
      }
      const loss::ImitationLoss l = batch_loss(rows, pointers);
      optimiser.zero_grad();
      l.total.backward();
      if (config.gradient_clip_norm > 0.0)
        torch::nn::utils::clip_grad_norm_(model.net->parameters(), config.gradient_clip_norm);
      optimiser.step();
      train_sums.add(l, rows.size(), imitated(rows));
      if (run.on_batch) run.on_batch(b + 1, batches);
    }
    ImitationEpoch record;
    record.epoch = epoch;
    record.train_loss = train_sums.total / train_sums.rows;
    record.train_nll = train_sums.mean_nll();
    record.train_entropy = train_sums.mean_entropy();
    record.train_value = train_sums.value / train_sums.rows;
    if (!val.empty()) {
      at::NoGradGuard no_grad;
      LossSums val_sums;
      for (std::size_t begin = 0; begin < val.size(); begin += batch) {
        const std::size_t end = std::min(val.size(), begin + batch);
        rows.clear();
        pointers.clear();
        for (std::size_t i = begin; i < end; ++i) {
          rows.push_back(&val[i]);
          pointers.push_back(&val_states[i]);
        }
        val_sums.add(batch_loss(rows, pointers), rows.size(), imitated(rows));
      }
      record.val_loss = val_sums.total / val_sums.rows;
      record.val_nll = val_sums.mean_nll();
      record.val_entropy = val_sums.mean_entropy();
      record.val_value = val_sums.value / val_sums.rows;
    }
    const double selection = val.empty() ? record.train_loss : record.val_loss;
    if (selection < best_loss - config.min_improvement) {
      best_loss = selection;
      best_epoch = epoch;
      since_best = 0;
      record.best = true;
      model.info.training["best_epoch"] = std::to_string(epoch);
      model.info.training[val.empty() ? "train_loss" : "val_loss"] = number_text(selection);
      save_model(model, run.model_path);
    } else {
      ++since_best;
    }
    record.seconds = now_s() - epoch_start;
    result.history.push_back(record);

    save_model(model, checkpoint);
    torch::save(optimiser, optimiser_path);
    nlohmann::json history = nlohmann::json::array();
    for (const ImitationEpoch& e : result.history) history.push_back(epoch_json(e));
    write_text_atomically(state_path, nlohmann::json{{"epoch", epoch},
                                                     {"best_epoch", best_epoch},
                                                     {"best_loss", best_loss},
                                                     {"since_best", since_best},
                                                     {"train_steps", result.train_steps},
                                                     {"val_steps", result.val_steps},
                                                     {"history", history}}
                                          .dump(1));
    if (run.on_epoch) run.on_epoch(result.history, config.epochs);
  }
  result.early_stopped = since_best >= config.patience;
  result.best_epoch = best_epoch;
  result.best_loss = best_loss;
  result.wall_s = now_s() - start;
  return result;
}

}  // namespace rhp::heuristic
