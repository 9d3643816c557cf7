#include "rhp/heuristic/learned/ppo.h"

#include <ATen/core/grad_mode.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>
#include <torch/serialize.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "rhp/heuristic/learned/inference.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/losses.h"
#include "rhp/heuristic/learned/model_file.h"
#include "rhp/sim/task_generator.h"
#include "training_support.h"

namespace rhp::heuristic {

// The checkpoint's history: every field by its name.
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(PpoIteration, iteration, episodes, transitions,
                                   rollout_success_rate, rollout_drop_rate, rollout_mean_return,
                                   rollout_mean_actions, baseline_value_before,
                                   baseline_value_after, baseline_kl, surrogate, value_loss,
                                   entropy, advantage_mean, advantage_std, kl, clip_fraction,
                                   evaluated, eval_success_rate, eval_mean_actions,
                                   eval_action_efficiency, eval_mean_return, rollout_s, optimise_s,
                                   eval_s, seconds)

namespace {

using training::now_s;
using training::number_text;
using training::shuffle;
using training::write_text_atomically;

// Streams of a training run, apart from each other and from the tasks' own.
constexpr std::uint64_t kRolloutStream = 11;
constexpr std::uint64_t kShuffleStream = 12;
constexpr std::uint64_t kEvalStream = 13;
constexpr std::uint64_t kExecutionStream = 1;
constexpr std::uint64_t kSamplingStream = 2;
// Rows per gradient-free forward over a whole batch (bounds its activations).
constexpr std::int64_t kForwardChunk = 256;

int default_threads(int threads) {
  return threads > 0 ? threads
                     : static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
}

/// What a checkpoint must share with the configuration resuming it: everything that decides the
/// tasks, the seeds and the kind of update.
nlohmann::json run_identity(const PpoConfig& c, sim::ActionSpaceKind space) {
  return {{"action_space", sim::to_string(space)},
          {"episodes_per_iteration", c.episodes_per_iteration},
          {"task_seed", c.task_seed},
          {"eval_task_seed", c.eval_task_seed},
          {"eval_tasks", c.eval_tasks},
          {"seed", c.seed},
          {"eval_greedy", c.eval_greedy},
          {"baseline_update", c.baseline_update},
          {"advantage", to_string(c.advantage)}};
}

/// One iteration's batch as tensors. Every state of every episode is rendered once (row order:
/// episode by episode, s_0..s_T); transition k acts in state_row[k] and lands in next_row[k].
struct Batch {
  sim::ActionSpaceKind kind = sim::ActionSpaceKind::kContinuous;
  torch::Tensor images;       ///< [N, C, S, S]
  torch::Tensor features;     ///< [N, F]
  torch::Tensor state_row;    ///< [M] int64
  torch::Tensor next_row;     ///< [M] int64
  torch::Tensor reward;       ///< [M] float32, network units (reward / value_scale)
  torch::Tensor terminal;     ///< [M] float32 0/1
  torch::Tensor segment_end;  ///< [M] float32 0/1
  torch::Tensor actions;      ///< [M, 4] float32 (normalised) or [M] int64
  [[nodiscard]] std::int64_t transitions() const { return state_row.size(0); }
};

Batch make_batch(const std::vector<PolicyEpisode>& episodes, const ModelInfo& info) {
  Batch b;
  b.kind = info.action_space;
  const bool continuous = b.kind == sim::ActionSpaceKind::kContinuous;
  std::vector<const sim::SceneState*> states;
  std::vector<std::int64_t> state_row;
  std::vector<std::int64_t> next_row;
  std::vector<float> actions;
  std::vector<std::int64_t> primitives;
  for (const PolicyEpisode& e : episodes) {
    if (e.actions_taken == 0) continue;
    const auto first = static_cast<std::int64_t>(states.size());
    for (const sim::SceneState& s : e.states) states.push_back(&s);
    for (int t = 0; t < e.actions_taken; ++t) {
      state_row.push_back(first + t);
      next_row.push_back(first + t + 1);
      if (continuous) {
        for (double a : e.actions[static_cast<std::size_t>(t)])
          actions.push_back(static_cast<float>(a));
      } else {
        primitives.push_back(e.primitives[static_cast<std::size_t>(t)]);
      }
    }
  }
  const TransitionFlags flags = transition_flags(episodes);
  const auto m = static_cast<std::int64_t>(state_row.size());
  const EncodedBatch encoded = encode_states(states, info);
  b.images = encoded.images.clone();
  b.features = encoded.features.clone();
  b.state_row = torch::tensor(state_row, torch::kLong);
  b.next_row = torch::tensor(next_row, torch::kLong);
  std::vector<float> reward;
  std::vector<float> terminal;
  std::vector<float> end;
  const double scale = info.normalisation.value_scale;
  for (std::size_t k = 0; k < flags.reward.size(); ++k) {
    reward.push_back(static_cast<float>(flags.reward[k] / scale));
    terminal.push_back(flags.terminal[k] ? 1.0F : 0.0F);
    end.push_back(flags.segment_end[k] ? 1.0F : 0.0F);
  }
  b.reward = torch::tensor(reward, torch::kFloat32);
  b.terminal = torch::tensor(terminal, torch::kFloat32);
  b.segment_end = torch::tensor(end, torch::kFloat32);
  b.actions = continuous ? torch::tensor(actions, torch::kFloat32).reshape({m, 4})
                         : torch::tensor(primitives, torch::kLong);
  return b;
}

/// The network's outputs on every rendered state of a batch, without gradients.
struct BatchOutputs {
  torch::Tensor value;    ///< [N], network units
  torch::Tensor mean;     ///< [N, D] (continuous)
  torch::Tensor log_std;  ///< [D] (continuous)
  torch::Tensor logits;   ///< [N, K] (discrete)

  /// The policy in the states of `rows` (indices into N).
  [[nodiscard]] PolicyDistribution policy(sim::ActionSpaceKind kind,
                                          const torch::Tensor& rows) const {
    PolicyDistribution p;
    p.kind = kind;
    if (kind == sim::ActionSpaceKind::kContinuous) {
      p.mean = mean.index_select(0, rows);
      p.log_std = log_std;
    } else {
      p.logits = logits.index_select(0, rows);
    }
    return p;
  }
};

BatchOutputs forward_all(Model& model, const Batch& b) {
  at::NoGradGuard no_grad;
  std::vector<torch::Tensor> values;
  std::vector<torch::Tensor> policy;
  BatchOutputs out;
  const std::int64_t n = b.images.size(0);
  for (std::int64_t begin = 0; begin < n; begin += kForwardChunk) {
    const std::int64_t length = std::min(kForwardChunk, n - begin);
    const NetworkOutput o =
        model.net->forward(b.images.narrow(0, begin, length), b.features.narrow(0, begin, length));
    values.push_back(o.value);
    if (b.kind == sim::ActionSpaceKind::kContinuous) {
      policy.push_back(o.policy.mean);
      out.log_std = o.policy.log_std.detach().clone();
    } else {
      policy.push_back(o.policy.logits);
    }
  }
  out.value = torch::cat(values);
  (b.kind == sim::ActionSpaceKind::kContinuous ? out.mean : out.logits) = torch::cat(policy);
  return out;
}

NetworkOutput forward_rows(Model& model, const Batch& b, const torch::Tensor& state_rows) {
  return model.net->forward(b.images.index_select(0, state_rows),
                            b.features.index_select(0, state_rows));
}

/// Mini-batches of transition indices, one shuffled order per pass.
std::vector<torch::Tensor> minibatches(std::int64_t transitions, int batch, sim::Rng& rng) {
  std::vector<std::int64_t> order(static_cast<std::size_t>(transitions));
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::int64_t>(i);
  shuffle(order, rng);
  std::vector<torch::Tensor> out;
  for (std::size_t begin = 0; begin < order.size(); begin += static_cast<std::size_t>(batch)) {
    const std::size_t end = std::min(order.size(), begin + static_cast<std::size_t>(batch));
    out.push_back(
        torch::tensor(std::vector<std::int64_t>(order.begin() + static_cast<std::ptrdiff_t>(begin),
                                                order.begin() + static_cast<std::ptrdiff_t>(end)),
                      torch::kLong));
  }
  return out;
}

void optimiser_step(torch::optim::Adam& optimiser, Model& model, const torch::Tensor& loss,
                    double clip_norm) {
  optimiser.zero_grad();
  loss.backward();
  if (clip_norm > 0.0) torch::nn::utils::clip_grad_norm_(model.net->parameters(), clip_norm);
  optimiser.step();
}

/// The roll-outs of `iteration` (1-based): the tasks and seeds one process would run.
PolicyRunOptions rollout_options(const sim::SimConfig& sim, sim::ActionSpaceKind kind,
                                 const PpoConfig& config, int iteration, int threads) {
  PolicyRunOptions options;
  options.sim = sim;
  options.space = kind;
  options.task_seed = config.task_seed;
  options.first_task = (iteration - 1) * config.episodes_per_iteration;
  options.tasks = config.episodes_per_iteration;
  options.seed = sim::Rng::derive(config.seed, kRolloutStream).next_u64();
  options.threads = threads;
  return options;
}

/// The message from the primary to the other processes of a shared run: the iteration (i32) and
/// the network's weights (libtorch's archive); empty when the run is over.
std::string iteration_message(int iteration, const Model& model) {
  std::ostringstream weights;
  torch::serialize::OutputArchive archive;
  model.net->save(archive);
  archive.save_to(weights);
  const auto number = static_cast<std::int32_t>(iteration);
  return std::string(reinterpret_cast<const char*>(&number), sizeof number) + weights.str();
}

/// Reads iteration_message into `model`; returns the iteration.
int read_iteration_message(const std::string& message, Model& model) {
  std::int32_t iteration = 0;
  if (message.size() < sizeof iteration)
    throw std::runtime_error("ppo: malformed message from the primary process");
  std::memcpy(&iteration, message.data(), sizeof iteration);
  std::istringstream weights(message.substr(sizeof iteration));
  torch::serialize::InputArchive archive;
  archive.load_from(weights);
  at::NoGradGuard no_grad;
  model.net->load(archive);
  return iteration;
}

/// A process other than the primary in a shared run: the iterations' roll-out shares with the
/// weights the primary sends, until it says the run is over.
PpoResult roll_out_for_primary(Model model, const sim::SimConfig& sim, const PpoConfig& config,
                               const PpoRun& run, int rollout_threads) {
  const PpoPartition& partition = run.partition;
  PpoResult result;
  result.files = ppo_files(run.out_dir);
  for (std::string message = partition.broadcast(""); !message.empty();
       message = partition.broadcast("")) {
    const int iteration = read_iteration_message(message, model);
    ScopedInferenceThreads one_per_worker(1);
    const LearnedHeuristic policy(model);
    PolicyRunOptions options =
        rollout_options(sim, model.info.action_space, config, iteration, rollout_threads);
    options.part = partition.part;
    options.parts = partition.parts;
    partition.gather_episodes(run_policy_episodes(policy, options));
  }
  return result;
}

PolicyEvaluation evaluate_held_out(const Model& model, const sim::SimConfig& sim,
                                   const PpoConfig& config, int threads) {
  LearnedHeuristicOptions options;
  options.greedy = config.eval_greedy;
  const LearnedHeuristic policy(model, options);
  PolicyRunOptions run;
  run.sim = sim;
  run.space = model.info.action_space;
  run.task_seed = config.eval_task_seed;
  run.tasks = config.eval_tasks;
  run.seed = sim::Rng::derive(config.seed, kEvalStream).next_u64();
  run.record = false;
  run.threads = threads;
  return summarise_policy_episodes(run_policy_episodes(policy, run));
}

}  // namespace

std::vector<PolicyEpisode> run_policy_episodes(const sim::Heuristic& policy,
                                               const PolicyRunOptions& options) {
  if (options.tasks < 0) throw std::invalid_argument("run_policy_episodes: negative task count");
  if (options.parts < 1 || options.part < 0 || options.part >= options.parts)
    throw std::invalid_argument("run_policy_episodes: share " + std::to_string(options.part) +
                                " of " + std::to_string(options.parts));
  sim::validate(options.sim);
  const sim::TaskGenerator generator(options.sim.task, options.sim.world);
  std::vector<int> positions;  // this share's episodes k
  for (int k = options.part; k < options.tasks; k += options.parts) positions.push_back(k);
  const int share = static_cast<int>(positions.size());
  const int threads = std::max(1, std::min(share, default_threads(options.threads)));
  std::vector<std::unique_ptr<sim::Heuristic>> clones;
  for (int t = 0; t < threads; ++t) clones.push_back(policy.clone());
  std::vector<PolicyEpisode> episodes(positions.size());
  std::atomic<int> next{0};
  std::mutex failure_mutex;
  std::exception_ptr failure;

  auto worker = [&](sim::Heuristic& heuristic) {
    try {
      std::vector<const sim::SceneState*> one(1);
      std::vector<sim::HeuristicOutput> out;
      for (int j = next.fetch_add(1); j < share; j = next.fetch_add(1)) {
        const int index = options.first_task + positions[static_cast<std::size_t>(j)];
        const sim::Task task = generator.generate(options.task_seed, index);
        const auto stream = static_cast<std::uint64_t>(index);
        const std::uint64_t execution_seed =
            sim::Rng::derive(sim::Rng::derive(options.seed, kExecutionStream).next_u64(), stream)
                .next_u64();
        sim::Rng sampling =
            sim::Rng::derive(sim::Rng::derive(options.seed, kSamplingStream).next_u64(), stream);
        std::vector<sim::Rng*> rngs{&sampling};
        sim::Episode episode(task, options.sim, options.space, execution_seed);
        const sim::ActionSpace& space = episode.action_space();
        const sim::ContinuousVector lo = space.lower_bound();
        const sim::ContinuousVector hi = space.upper_bound();
        PolicyEpisode& record = episodes[static_cast<std::size_t>(j)];
        record.task_index = index;
        record.objects = static_cast<int>(task.objects.size());
        while (!episode.done()) {
          const sim::Observation& observation = episode.observe();
          one[0] = &observation.scene;
          heuristic.evaluate(one, space, rngs, out);
          const sim::PolicySample& sample = out[0].sample;
          if (options.record) {
            record.states.push_back(observation.scene);
            sim::ContinuousVector u{};
            if (options.space == sim::ActionSpaceKind::kContinuous) {
              for (std::size_t d = 0; d < 4; ++d)
                u[d] = (sample.raw[d] - 0.5 * (lo[d] + hi[d])) / (0.5 * (hi[d] - lo[d]));
            }
            record.actions.push_back(u);
            record.primitives.push_back(sample.primitive);
          }
          const sim::StepResult step = episode.step(sample.action);
          if (options.record) record.rewards.push_back(step.reward);
        }
        if (options.record && episode.actions_taken() > 0)
          record.states.push_back(episode.observe().scene);
        record.outcome = episode.outcome();
        record.actions_taken = episode.actions_taken();
        record.total_reward = episode.total_reward();
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
      next.store(share);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads && share > 0; ++t)
    pool.emplace_back(worker, std::ref(*clones[static_cast<std::size_t>(t)]));
  for (std::thread& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  return episodes;
}

PolicyEvaluation summarise_policy_episodes(const std::vector<PolicyEpisode>& episodes) {
  PolicyEvaluation s;
  s.tasks = static_cast<int>(episodes.size());
  double actions = 0.0;
  double efficiency = 0.0;
  double reward = 0.0;
  for (const PolicyEpisode& e : episodes) {
    actions += e.actions_taken;
    reward += e.total_reward;
    if (e.outcome == sim::Outcome::kSuccess) {
      ++s.successes;
      efficiency += sim::action_efficiency(e.objects, e.actions_taken);
    }
    if (e.outcome == sim::Outcome::kDropped) ++s.drops;
    if (e.outcome == sim::Outcome::kTimeout) ++s.timeouts;
  }
  if (s.tasks > 0) {
    s.success_rate = static_cast<double>(s.successes) / s.tasks;
    s.mean_actions = actions / s.tasks;
    s.mean_return = reward / s.tasks;
  }
  if (s.successes > 0) s.action_efficiency_mean = efficiency / s.successes;
  return s;
}

TransitionFlags transition_flags(const std::vector<PolicyEpisode>& episodes) {
  TransitionFlags f;
  for (const PolicyEpisode& e : episodes) {
    if (static_cast<int>(e.rewards.size()) != e.actions_taken ||
        (e.actions_taken > 0 && static_cast<int>(e.states.size()) != e.actions_taken + 1))
      throw std::invalid_argument("transition_flags: episode of task " +
                                  std::to_string(e.task_index) + " was not recorded");
    const bool terminal =
        e.outcome == sim::Outcome::kSuccess || e.outcome == sim::Outcome::kDropped;
    for (int t = 0; t < e.actions_taken; ++t) {
      const bool last = t + 1 == e.actions_taken;
      f.reward.push_back(e.rewards[static_cast<std::size_t>(t)]);
      f.terminal.push_back(last && terminal);
      f.segment_end.push_back(last);
    }
  }
  return f;
}

PpoFiles ppo_files(const std::string& out_dir) {
  const std::filesystem::path dir(out_dir);
  PpoFiles f;
  f.last_model = (dir / "last.model").string();
  f.optimiser = (dir / "last.model.optim").string();
  f.state = (dir / "checkpoint.json").string();
  f.best_model = (dir / "best.model").string();
  return f;
}

PpoResult train_ppo(const sim::SimConfig& sim_config, const PpoConfig& config, const PpoRun& run) {
  validate(config);
  sim::validate(sim_config);
  if (run.out_dir.empty()) throw std::invalid_argument("ppo: no output directory");
  const double start = now_s();
  std::filesystem::create_directories(run.out_dir);
  PpoResult result;
  result.files = ppo_files(run.out_dir);
  const PpoFiles& files = result.files;
  const bool resuming = run.resume && std::filesystem::exists(files.state);
  const std::string source = resuming ? files.last_model : run.init_model;
  if (source.empty()) throw std::invalid_argument("ppo: no initial model (--init)");

  // The model must fit this simulation's action space; its own image spec is kept.
  Model model = load_model(source);
  const std::unique_ptr<sim::ActionSpace> space =
      sim::make_action_space(model.info.action_space, sim_config.actions);
  check_model_matches(model.info, requirements_for(*space, model.info.image), source);
  const sim::ActionSpaceKind kind = model.info.action_space;
  const double gamma = sim_config.reward.discount;
  const int rollout_threads = default_threads(config.threads);
  const int optimiser_threads = default_threads(run.optimiser_threads);
  const PpoPartition& partition = run.partition;
  if (partition.parts < 1 || partition.part < 0 || partition.part >= partition.parts)
    throw std::invalid_argument("ppo: process " + std::to_string(partition.part) + " of " +
                                std::to_string(partition.parts));
  const bool shared = partition.parts > 1;
  if (shared && (!partition.broadcast || !partition.gather_episodes))
    throw std::invalid_argument("ppo: a shared run needs its broadcast and gather");
  if (shared && partition.part != 0)
    return roll_out_for_primary(std::move(model), sim_config, config, run, rollout_threads);
  set_inference_threads(optimiser_threads);

  model.net->train();
  torch::optim::Adam optimiser(model.net->parameters(), torch::optim::AdamOptions(config.lr));
  int first_iteration = 1;
  if (resuming) {
    nlohmann::json state;
    int checkpoint_iteration = 0;
    try {
      std::ifstream in(files.state);
      state = nlohmann::json::parse(in);
      checkpoint_iteration = state.at("iteration").get<int>();
      for (const nlohmann::json& i : state.at("history"))
        result.history.push_back(i.get<PpoIteration>());
      result.best_iteration = state.at("best_iteration").get<int>();
      result.best_success_rate = state.at("best_success_rate").get<double>();
    } catch (const std::exception& e) {
      throw ModelFileError("checkpoint '" + files.state + "': " + e.what());
    }
    const nlohmann::json identity = run_identity(config, kind);
    if (state.value("identity", nlohmann::json()) != identity)
      throw std::invalid_argument("ppo: checkpoint '" + files.state + "' was written by " +
                                  state.value("identity", nlohmann::json()).dump() +
                                  ", this configuration is " + identity.dump());
    const auto saved = model.info.training.find("iteration");
    if (saved == model.info.training.end() || saved->second != std::to_string(checkpoint_iteration))
      throw ModelFileError("checkpoint '" + files.state + "' is at iteration " +
                           std::to_string(checkpoint_iteration) + " but '" + files.last_model +
                           "' at " + (saved == model.info.training.end() ? "none" : saved->second) +
                           ": the run stopped while writing its checkpoint; resume is not safe");
    torch::load(optimiser, files.optimiser);
    first_iteration = checkpoint_iteration + 1;
    result.resumed = true;
  }

  model.info.training.insert(run.training_info.begin(), run.training_info.end());
  model.info.training["stage"] = "ppo";
  model.info.training["ppo_episodes_per_iteration"] = std::to_string(config.episodes_per_iteration);
  model.info.training["ppo_epochs"] = std::to_string(config.epochs);
  model.info.training["ppo_batch"] = std::to_string(config.batch);
  model.info.training["ppo_lr"] = number_text(config.lr);
  model.info.training["ppo_clip_epsilon"] = number_text(config.clip_epsilon);
  model.info.training["ppo_value_weight"] = number_text(config.value_weight);
  model.info.training["ppo_entropy_bonus"] = number_text(config.entropy_bonus);
  model.info.training["ppo_advantage"] = to_string(config.advantage);
  model.info.training["ppo_gae_lambda"] = number_text(config.gae_lambda);
  model.info.training["ppo_normalise_advantages"] = config.normalise_advantages ? "true" : "false";
  model.info.training["ppo_baseline_update"] = config.baseline_update ? "true" : "false";
  model.info.training["ppo_baseline_epochs"] = std::to_string(config.baseline_epochs);
  model.info.training["ppo_baseline_kl_weight"] = number_text(config.baseline_kl_weight);
  model.info.training["ppo_task_seed"] = std::to_string(config.task_seed);
  model.info.training["ppo_eval_task_seed"] = std::to_string(config.eval_task_seed);
  model.info.training["ppo_seed"] = std::to_string(config.seed);
  model.info.training["discount"] = number_text(gamma);

  auto progress = [&](const std::string& phase, int done, int total) {
    if (run.on_progress) run.on_progress(phase, done, total);
  };
  auto evaluate = [&](PpoIteration& record) {
    const double eval_start = now_s();
    progress("eval", 0, 1);
    PolicyEvaluation e;
    {
      ScopedInferenceThreads one_per_worker(1);
      e = evaluate_held_out(model, sim_config, config, rollout_threads);
    }
    progress("eval", 1, 1);
    record.evaluated = true;
    record.eval_success_rate = e.success_rate;
    record.eval_mean_actions = e.mean_actions;
    record.eval_action_efficiency = e.action_efficiency_mean;
    record.eval_mean_return = e.mean_return;
    record.eval_s = now_s() - eval_start;
  };

  if (run.on_start) run.on_start(first_iteration, config.iterations);
  if (!resuming) {
    model.info.training["iteration"] = "0";
    PpoIteration initial;
    evaluate(initial);
    initial.seconds = initial.eval_s;
    result.history.push_back(initial);
    result.best_iteration = 0;
    result.best_success_rate = initial.eval_success_rate;
    save_model(model, files.best_model);
  }

  loss::PpoCoefficients coefficients;
  coefficients.clip_epsilon = config.clip_epsilon;
  coefficients.value_weight = config.value_weight;
  coefficients.entropy_bonus = config.entropy_bonus;

  for (int iteration = first_iteration; iteration <= config.iterations; ++iteration) {
    const double iteration_start = now_s();
    PpoIteration record;
    record.iteration = iteration;

    // ---- 1. Roll-outs with the current policy ----
    progress("roll-outs", 0, 1);
    std::vector<PolicyEpisode> episodes;
    {
      ScopedInferenceThreads one_per_worker(1);
      const LearnedHeuristic policy(model);
      PolicyRunOptions options =
          rollout_options(sim_config, kind, config, iteration, rollout_threads);
      if (!shared) {
        episodes = run_policy_episodes(policy, options);
      } else {
        // Process r's j-th episode is position r + j * parts: interleaved back into task order.
        partition.broadcast(iteration_message(iteration, model));
        options.part = 0;
        options.parts = partition.parts;
        std::vector<std::vector<PolicyEpisode>> shares =
            partition.gather_episodes(run_policy_episodes(policy, options));
        episodes.resize(static_cast<std::size_t>(config.episodes_per_iteration));
        std::size_t received = 0;
        for (std::size_t r = 0; r < shares.size(); ++r)
          for (std::size_t j = 0; j < shares[r].size(); ++j, ++received) {
            const std::size_t position = r + j * shares.size();
            if (position >= episodes.size() ||
                shares[r][j].task_index != options.first_task + static_cast<int>(position))
              throw std::runtime_error("ppo: process " + std::to_string(r) +
                                       " sent an episode out of its share");
            episodes[position] = std::move(shares[r][j]);
          }
        if (received != episodes.size())
          throw std::runtime_error("ppo: the processes sent " + std::to_string(received) +
                                   " episodes of " + std::to_string(episodes.size()));
      }
    }
    const PolicyEvaluation rollouts = summarise_policy_episodes(episodes);
    record.episodes = rollouts.tasks;
    record.rollout_success_rate = rollouts.success_rate;
    record.rollout_drop_rate =
        rollouts.tasks > 0 ? static_cast<double>(rollouts.drops) / rollouts.tasks : 0.0;
    record.rollout_mean_return = rollouts.mean_return;
    record.rollout_mean_actions = rollouts.mean_actions;
    record.rollout_s = now_s() - iteration_start;
    progress("roll-outs", 1, 1);

    const double optimise_start = now_s();
    const Batch batch = make_batch(episodes, model.info);
    episodes.clear();
    episodes.shrink_to_fit();
    const std::int64_t m = batch.transitions();
    record.transitions = static_cast<int>(m);
    const double scale = model.info.normalisation.value_scale;
    if (m > 0) {
      // ---- 2. theta_old: the collecting policy and its values ----
      const BatchOutputs old_outputs = forward_all(model, batch);
      const PolicyDistribution old_policy = old_outputs.policy(kind, batch.state_row);
      const torch::Tensor old_log_prob = old_policy.log_prob(batch.actions).detach();
      const torch::Tensor collecting_target = loss::one_step_target(
          batch.reward, old_outputs.value.index_select(0, batch.next_row), batch.terminal, gamma);
      record.baseline_value_before =
          loss::value_regression(old_outputs.value.index_select(0, batch.state_row),
                                 collecting_target)
              .item<double>() *
          scale * scale;
      sim::Rng shuffle_rng = sim::Rng::derive(
          config.seed, kShuffleStream * 1000003ULL + static_cast<std::uint64_t>(iteration));

      // ---- 3. The baseline update (Eq. 2) ----
      BatchOutputs baseline = old_outputs;
      if (config.baseline_update) {
        const int steps_per_pass = static_cast<int>((m + config.batch - 1) / config.batch);
        int step = 0;
        for (int pass = 0; pass < config.baseline_epochs; ++pass) {
          for (const torch::Tensor& rows : minibatches(m, config.batch, shuffle_rng)) {
            const NetworkOutput out =
                forward_rows(model, batch, batch.state_row.index_select(0, rows));
            const PolicyDistribution old_rows =
                old_outputs.policy(kind, batch.state_row.index_select(0, rows));
            const loss::BaselineLoss l = loss::baseline_update_loss(
                out.value, collecting_target.index_select(0, rows),
                kl_divergence(old_rows, out.policy), config.baseline_kl_weight);
            optimiser_step(optimiser, model, l.total, config.gradient_clip_norm);
            progress("baseline", ++step, steps_per_pass * config.baseline_epochs);
          }
        }
        baseline = forward_all(model, batch);
        record.baseline_value_after =
            loss::value_regression(baseline.value.index_select(0, batch.state_row),
                                   collecting_target)
                .item<double>() *
            scale * scale;
        record.baseline_kl =
            kl_divergence(old_policy, baseline.policy(kind, batch.state_row)).mean().item<double>();
      } else {
        record.baseline_value_after = record.baseline_value_before;
      }

      // ---- 4. PPO (Eq. 1) with the baseline's targets and advantages ----
      const torch::Tensor v_state = baseline.value.index_select(0, batch.state_row);
      const torch::Tensor v_next = baseline.value.index_select(0, batch.next_row);
      const torch::Tensor target =
          loss::one_step_target(batch.reward, v_next, batch.terminal, gamma);
      torch::Tensor advantage =
          config.advantage == AdvantageEstimator::kGae
              ? loss::gae_advantage(batch.reward, v_state, v_next, batch.terminal,
                                    batch.segment_end, gamma, config.gae_lambda)
              : loss::one_step_advantage(batch.reward, v_state, v_next, batch.terminal, gamma);
      record.advantage_mean = advantage.mean().item<double>() * scale;
      record.advantage_std = m > 1 ? advantage.std().item<double>() * scale : 0.0;
      if (config.normalise_advantages && m > 1)
        advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8);

      const int steps_per_pass = static_cast<int>((m + config.batch - 1) / config.batch);
      double surrogate = 0.0;
      double value = 0.0;
      double entropy = 0.0;
      double rows_seen = 0.0;
      int step = 0;
      for (int pass = 0; pass < config.epochs; ++pass) {
        for (const torch::Tensor& rows : minibatches(m, config.batch, shuffle_rng)) {
          const NetworkOutput out =
              forward_rows(model, batch, batch.state_row.index_select(0, rows));
          const loss::PpoLoss l = loss::ppo_loss(
              out.policy.log_prob(batch.actions.index_select(0, rows)),
              old_log_prob.index_select(0, rows), advantage.index_select(0, rows), out.value,
              target.index_select(0, rows), out.policy.entropy(), coefficients);
          optimiser_step(optimiser, model, l.total, config.gradient_clip_norm);
          const auto n = static_cast<double>(rows.size(0));
          surrogate += n * l.surrogate.item<double>();
          value += n * l.value.item<double>();
          entropy += n * l.entropy.item<double>();
          rows_seen += n;
          progress("ppo", ++step, steps_per_pass * config.epochs);
        }
      }
      record.surrogate = surrogate / rows_seen;
      record.value_loss = value / rows_seen * scale * scale;
      record.entropy = entropy / rows_seen;
      const BatchOutputs after = forward_all(model, batch);
      const PolicyDistribution new_policy = after.policy(kind, batch.state_row);
      record.kl = kl_divergence(old_policy, new_policy).mean().item<double>();
      record.clip_fraction = loss::ppo_clip_fraction(new_policy.log_prob(batch.actions),
                                                     old_log_prob, config.clip_epsilon);
      for (const double v : {record.surrogate, record.value_loss, record.entropy, record.kl,
                             record.baseline_value_after, record.baseline_kl})
        if (!std::isfinite(v))
          throw std::runtime_error("ppo: iteration " + std::to_string(iteration) +
                                   " produced a non-finite loss; lower ppo.lr");
    }
    record.optimise_s = now_s() - optimise_start;

    // ---- 5. Held-out evaluation ----
    if (iteration % config.eval_every == 0 || iteration == config.iterations) evaluate(record);
    model.info.training["iteration"] = std::to_string(iteration);
    if (record.evaluated && record.eval_success_rate > result.best_success_rate) {
      result.best_success_rate = record.eval_success_rate;
      result.best_iteration = iteration;
      model.info.training["eval_success_rate"] = number_text(record.eval_success_rate);
      save_model(model, files.best_model);
    }
    record.seconds = now_s() - iteration_start;
    result.history.push_back(record);

    // ---- Checkpoint ----
    save_model(model, files.last_model);
    torch::save(optimiser, files.optimiser + ".part");
    std::filesystem::rename(files.optimiser + ".part", files.optimiser);
    nlohmann::json history = nlohmann::json::array();
    for (const PpoIteration& i : result.history) history.push_back(nlohmann::json(i));
    write_text_atomically(files.state,
                          nlohmann::json{{"iteration", iteration},
                                         {"identity", run_identity(config, kind)},
                                         {"best_iteration", result.best_iteration},
                                         {"best_success_rate", result.best_success_rate},
                                         {"history", history}}
                              .dump(1));
    if (run.on_iteration) run.on_iteration(result.history, config.iterations);
  }
  if (shared) partition.broadcast("");  // the run is over: the other processes return
  result.wall_s = now_s() - start;
  return result;
}

}  // namespace rhp::heuristic
