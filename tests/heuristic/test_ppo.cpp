// PPO with the baseline update: the `ppo:` configuration (good and bad fixtures), the transitions'
// terminal and segment flags feeding the one-step advantage, the loss math at the level of the
// network's distributions (state-independent log-std, categorical) against hand-computed values,
// the entropy bonus's sign, the KL term of the baseline update holding the shared trunk's policy,
// and deterministic roll-outs whatever the worker count.
#include <ATen/core/grad_mode.h>
#include <gtest/gtest.h>
#include <torch/optim/adam.h>

#include <cmath>

#include "rhp/config/reader.h"
#include "rhp/heuristic/learned/inference.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/losses.h"
#include "rhp/heuristic/learned/network.h"
#include "rhp/heuristic/learned/ppo.h"
#include "rhp/heuristic/training_config.h"
#include "rhp/sim/task_generator.h"
#include "task_scene.h"
#include "tensor_literals.h"

namespace rhp::heuristic {
namespace {

constexpr double kTol = 1e-6;

using test_tensors::at;
using test_tensors::d;
using test_tensors::d2;

std::string data(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}

// ---- Configuration ----------------------------------------------------------------------------

// The shipped models' settings (tools/train_models.sh): what the file states, the rest the
// embedded defaults.
TEST(PpoConfigFile, TheDefaultModelsFileOverridesOnlyWhatItStates) {
  const TrainingConfig loaded =
      load_training_config_file(config::default_config_dir() + "/training_default_models.yaml");
  const TrainingConfig defaults;
  EXPECT_EQ(loaded.imitation.epochs, 20);
  EXPECT_EQ(loaded.imitation.patience, 4);
  EXPECT_EQ(loaded.imitation.lr, defaults.imitation.lr);
  EXPECT_EQ(loaded.ppo.episodes_per_iteration, 64);
  EXPECT_EQ(loaded.ppo.eval_every, 5);
  EXPECT_EQ(loaded.ppo.eval_tasks, 60);
  EXPECT_FALSE(loaded.ppo.eval_greedy);
  EXPECT_EQ(loaded.ppo.lr, defaults.ppo.lr);
  EXPECT_EQ(loaded.ppo.task_seed, defaults.ppo.task_seed);
  EXPECT_EQ(loaded.ppo.eval_task_seed, defaults.ppo.eval_task_seed);
  EXPECT_EQ(loaded.rrt.max_expansions, defaults.rrt.max_expansions);
}

TEST(PpoConfigFile, TheShippedFileIsTheEmbeddedDefaults) {
  const PpoConfig loaded =
      load_training_config_file(config::default_config_dir() + "/training.yaml").ppo;
  const PpoConfig c;
  EXPECT_EQ(loaded.iterations, c.iterations);
  EXPECT_EQ(loaded.episodes_per_iteration, c.episodes_per_iteration);
  EXPECT_EQ(loaded.epochs, c.epochs);
  EXPECT_EQ(loaded.batch, c.batch);
  EXPECT_EQ(loaded.lr, c.lr);
  EXPECT_EQ(loaded.clip_epsilon, c.clip_epsilon);
  EXPECT_EQ(loaded.value_weight, c.value_weight);
  EXPECT_EQ(loaded.entropy_bonus, c.entropy_bonus);
  EXPECT_EQ(loaded.advantage, c.advantage);
  EXPECT_EQ(loaded.gae_lambda, c.gae_lambda);
  EXPECT_EQ(loaded.normalise_advantages, c.normalise_advantages);
  EXPECT_EQ(loaded.baseline_update, c.baseline_update);
  EXPECT_EQ(loaded.baseline_epochs, c.baseline_epochs);
  EXPECT_EQ(loaded.baseline_kl_weight, c.baseline_kl_weight);
  EXPECT_EQ(loaded.gradient_clip_norm, c.gradient_clip_norm);
  EXPECT_EQ(loaded.eval_every, c.eval_every);
  EXPECT_EQ(loaded.eval_tasks, c.eval_tasks);
  EXPECT_EQ(loaded.eval_greedy, c.eval_greedy);
  EXPECT_EQ(loaded.task_seed, c.task_seed);
  EXPECT_EQ(loaded.eval_task_seed, c.eval_task_seed);
  EXPECT_EQ(loaded.seed, c.seed);
  EXPECT_EQ(loaded.threads, c.threads);
  EXPECT_NO_THROW(validate(loaded));
}

TEST(PpoConfigFile, TheAblationFixtureLoadsItsValues) {
  const TrainingConfig loaded = load_training_config_file(data("good_ppo_ablation.yaml"));
  EXPECT_EQ(loaded.ppo.iterations, 12);
  EXPECT_FALSE(loaded.ppo.baseline_update);
  EXPECT_EQ(loaded.ppo.advantage, AdvantageEstimator::kGae);
  EXPECT_EQ(loaded.ppo.gae_lambda, 0.9);
  EXPECT_EQ(loaded.ppo.eval_task_seed, 4242U);
  EXPECT_EQ(loaded.ppo.batch, PpoConfig{}.batch) << "absent keys keep their defaults";
  EXPECT_EQ(loaded.imitation.epochs, ImitationConfig{}.epochs) << "absent sections too";
}

/// The message of the ConfigError that loading `file` throws ("" if it loads).
std::string load_error(const std::string& file) {
  try {
    (void)load_training_config_file(data(file));
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(PpoConfigFile, BadValuesAreRefusedWithFileKeyValueAndRange) {
  const std::string clip = load_error("bad_ppo_clip_epsilon.yaml");
  EXPECT_NE(clip.find("bad_ppo_clip_epsilon.yaml"), std::string::npos) << clip;
  EXPECT_NE(clip.find("ppo.clip_epsilon"), std::string::npos) << clip;
  EXPECT_NE(clip.find("1.5"), std::string::npos) << clip;
  EXPECT_NE(clip.find("0.9"), std::string::npos) << "the allowed range: " << clip;

  const std::string advantage = load_error("bad_ppo_advantage.yaml");
  EXPECT_NE(advantage.find("ppo.advantage"), std::string::npos) << advantage;
  EXPECT_NE(advantage.find("monte_carlo"), std::string::npos) << advantage;
  EXPECT_NE(advantage.find("gae"), std::string::npos) << "the allowed values: " << advantage;

  const std::string seeds = load_error("bad_ppo_held_out_seed.yaml");
  EXPECT_NE(seeds.find("ppo.eval_task_seed"), std::string::npos) << seeds;
  EXPECT_NE(seeds.find("task_seed"), std::string::npos) << seeds;

  const std::string unknown = load_error("bad_ppo_unknown_key.yaml");
  EXPECT_NE(unknown.find("kl_weight"), std::string::npos) << unknown;
}

TEST(PpoConfig, ValidateNamesTheField) {
  PpoConfig c;
  c.clip_epsilon = 0.0;
  EXPECT_THROW(validate(c), std::invalid_argument);
  c = PpoConfig{};
  c.eval_task_seed = c.task_seed;
  try {
    validate(c);
    FAIL() << "equal task seeds accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("eval_task_seed"), std::string::npos) << e.what();
  }
}

// ---- Transitions and advantages ---------------------------------------------------------------

PolicyEpisode recorded(sim::Outcome outcome, std::vector<double> rewards) {
  PolicyEpisode e;
  e.outcome = outcome;
  e.actions_taken = static_cast<int>(rewards.size());
  e.rewards = std::move(rewards);
  e.states.resize(e.rewards.size() + 1);
  e.actions.resize(e.rewards.size());
  e.primitives.assign(e.rewards.size(), -1);
  return e;
}

TEST(PpoTransitions, SuccessAndDropAreTerminalRunningOutOfActionsIsNot) {
  const std::vector<PolicyEpisode> episodes = {
      recorded(sim::Outcome::kSuccess, {-0.01, 0.99}),
      recorded(sim::Outcome::kTimeout, {-0.01, -0.01}),
      recorded(sim::Outcome::kDropped, {-1.01}),
  };
  const TransitionFlags f = transition_flags(episodes);
  ASSERT_EQ(f.reward.size(), 5U);
  EXPECT_EQ(f.terminal, (std::vector<bool>{false, true, false, false, true}));
  EXPECT_EQ(f.segment_end, (std::vector<bool>{false, true, false, true, true}));
  EXPECT_EQ(f.reward[1], 0.99);

  // The one-step advantage over these flags, gamma 0.9, V(s) = 0.5 and V(s') = 0.8 everywhere:
  // running transitions 0.r + 0.72 - 0.5; terminal ones r - 0.5; the timed-out last transition
  // bootstraps like a running one: -0.01 + 0.72 - 0.5 = 0.21.
  std::vector<double> terminal;
  for (bool t : f.terminal) terminal.push_back(t ? 1.0 : 0.0);
  const torch::Tensor r = torch::tensor(f.reward, torch::kFloat64);
  const torch::Tensor v = torch::full({5}, 0.5, torch::kFloat64);
  const torch::Tensor v_next = torch::full({5}, 0.8, torch::kFloat64);
  const torch::Tensor a =
      loss::one_step_advantage(r, v, v_next, torch::tensor(terminal, torch::kFloat64), 0.9);
  EXPECT_NEAR(at(a, 0), -0.01 + 0.72 - 0.5, kTol);
  EXPECT_NEAR(at(a, 1), 0.99 - 0.5, kTol);
  EXPECT_NEAR(at(a, 3), 0.21, kTol) << "out of actions is a truncation, not an end";
  EXPECT_NEAR(at(a, 4), -1.01 - 0.5, kTol);

  // GAE(0.5) runs within each episode only: A0 = delta0 + 0.45 delta1 for the first episode,
  // the trace cut at its end: A1 = delta1.
  std::vector<double> end;
  for (bool e : f.segment_end) end.push_back(e ? 1.0 : 0.0);
  const torch::Tensor g =
      loss::gae_advantage(r, v, v_next, torch::tensor(terminal, torch::kFloat64),
                          torch::tensor(end, torch::kFloat64), 0.9, 0.5);
  EXPECT_NEAR(at(g, 0), 0.21 + 0.45 * 0.49, kTol);
  EXPECT_NEAR(at(g, 1), 0.49, kTol);
  EXPECT_NEAR(at(g, 2), 0.21 + 0.45 * 0.21, kTol);
  EXPECT_NEAR(at(g, 3), 0.21, kTol);
}

TEST(PpoTransitions, AnUnrecordedEpisodeIsRefused) {
  PolicyEpisode e = recorded(sim::Outcome::kSuccess, {0.99});
  e.states.clear();
  EXPECT_THROW((void)transition_flags({e}), std::invalid_argument);
}

// ---- The network's distributions --------------------------------------------------------------

TEST(PolicyDistributions, GaussianWithAStateIndependentLogStd) {
  // Two rows share log_std (0, ln 2). Row 0: a = (1, 0), mean (0, 0); row 1: a = (0.5, 3), mean
  // (0.5, 1): log N = -z^2/2 - log sigma - ln(2 pi)/2 per dimension (see test_learned_losses).
  PolicyDistribution p;
  p.kind = sim::ActionSpaceKind::kContinuous;
  p.mean = d2({{0.0, 0.0}, {0.5, 1.0}});
  p.log_std = d({0.0, std::log(2.0)});
  const torch::Tensor lp = p.log_prob(d2({{1.0, 0.0}, {0.5, 3.0}}));
  EXPECT_NEAR(at(lp, 0), -3.0310242, kTol);
  EXPECT_NEAR(at(lp, 1), -0.9189385 - 0.5 - 0.6931472 - 0.9189385, kTol);
  // Entropy is the same in every state: 2 * 1.4189385 + ln 2.
  const torch::Tensor h = p.entropy();
  ASSERT_EQ(h.sizes(), (torch::IntArrayRef{2}));
  EXPECT_NEAR(at(h, 0), 3.5310242, kTol);
  EXPECT_NEAR(at(h, 1), 3.5310242, kTol);

  // KL(p || q), q with log_std (0, 0) and means shifted by (1, 0) in row 0 only:
  // per dimension log(sq/sp) + (sp^2 + dm^2) / (2 sq^2) - 1/2.
  // Row 0: (0 + (1 + 1)/2 - 0.5) + (-ln 2 + 4/2 - 0.5) = 0.5 + 0.8068528 = 1.3068528.
  // Row 1: 0 + 0.8068528.
  PolicyDistribution q = p;
  q.mean = d2({{1.0, 0.0}, {0.5, 1.0}});
  q.log_std = d({0.0, 0.0});
  const torch::Tensor kl = kl_divergence(p, q);
  EXPECT_NEAR(at(kl, 0), 1.3068528, kTol);
  EXPECT_NEAR(at(kl, 1), 0.8068528, kTol);
  EXPECT_NEAR(at(kl_divergence(p, p), 0), 0.0, 1e-12);
}

TEST(PolicyDistributions, Categorical) {
  // logits (0, ln 2, ln 3): p = (1/6, 1/3, 1/2); q uniform.
  PolicyDistribution p;
  p.kind = sim::ActionSpaceKind::kDiscrete;
  p.logits = d2({{0.0, std::log(2.0), std::log(3.0)}});
  const torch::Tensor action = torch::tensor(std::vector<int64_t>{1}, torch::kLong);
  EXPECT_NEAR(at(p.log_prob(action), 0), std::log(1.0 / 3.0), kTol);
  EXPECT_NEAR(at(p.entropy(), 0), 1.0114043, kTol);
  // KL(p || uniform) = ln 3 - H(p) = 1.0986123 - 1.0114043.
  PolicyDistribution q;
  q.kind = sim::ActionSpaceKind::kDiscrete;
  q.logits = d2({{0.0, 0.0, 0.0}});
  EXPECT_NEAR(at(kl_divergence(p, q), 0), 0.0872080, kTol);
  // KL(uniform || p) = -ln 3 - (ln(1/6) + ln(1/3) + ln(1/2)) / 3 = 0.0958940: not symmetric.
  EXPECT_NEAR(at(kl_divergence(q, p), 0), 0.0958940, kTol);
}

TEST(PpoLossSigns, TheEntropyBonusFlattensACategoricalPolicy) {
  // No advantage, a perfect value: total = -delta H(p). dH/dz_k = -p_k (ln p_k + H), so
  // d total / dz_k = delta p_k (ln p_k + H): positive for the likeliest primitive (descent
  // lowers it), negative for the least likely. delta = 0.1, p = (1/6, 1/3, 1/2), H = 1.0114043:
  // k = 0: 0.1 / 6 (ln(1/6) + H) = -0.0130059; k = 2: 0.05 (ln(1/2) + H) = 0.0159129.
  const torch::Tensor logits = d2({{0.0, std::log(2.0), std::log(3.0)}}).requires_grad_();
  const torch::Tensor zero = d({0.0});
  loss::PpoCoefficients c;
  c.entropy_bonus = 0.1;
  const loss::PpoLoss l =
      loss::ppo_loss(zero, zero, zero, zero, zero, loss::categorical_entropy(logits), c);
  EXPECT_NEAR(l.total.item<double>(), -0.1 * 1.0114043, kTol);
  l.total.backward();
  const torch::Tensor g = logits.grad()[0];
  EXPECT_NEAR(at(g, 0), -0.0130059, kTol);
  EXPECT_NEAR(at(g, 2), 0.0159129, kTol);
  EXPECT_NEAR(g.sum().item<double>(), 0.0, 1e-12);
}

TEST(PpoLossSigns, ClippingStopsTheGradientOnlyWhereItWouldPushTheRatioFurther) {
  // eps 0.1; the four cases of (ratio side, advantage sign), one per row, through ppo_loss:
  // only "ratio 1.3 with A > 0" and "ratio 0.7 with A < 0" are clipped (zero gradient).
  const torch::Tensor old_lp = d({0.0, 0.0, 0.0, 0.0});
  const torch::Tensor new_lp =
      d({std::log(1.3), std::log(1.3), std::log(0.7), std::log(0.7)}).requires_grad_();
  const torch::Tensor advantage = d({2.0, -2.0, 2.0, -2.0});
  const torch::Tensor zero = d({0.0, 0.0, 0.0, 0.0});
  const loss::PpoLoss l = loss::ppo_loss(new_lp, old_lp, advantage, zero, zero, zero,
                                         loss::PpoCoefficients{0.1, 0.5, 0.0});
  // min terms: min(2.6, 2.2) = 2.2; min(-2.6, -2.2) = -2.6; min(1.4, 1.8) = 1.4;
  // min(-1.4, -1.8) = -1.8: surrogate = -(2.2 - 2.6 + 1.4 - 1.8) / 4 = 0.2. Unclipped rows have
  // the gradient -rho A / 4.
  EXPECT_NEAR(l.surrogate.item<double>(), 0.2, kTol);
  l.total.backward();
  const torch::Tensor g = new_lp.grad();
  EXPECT_NEAR(at(g, 0), 0.0, 1e-12);
  EXPECT_NEAR(at(g, 1), 1.3 * 2.0 / 4.0, kTol);
  EXPECT_NEAR(at(g, 2), -0.7 * 2.0 / 4.0, kTol);
  EXPECT_NEAR(at(g, 3), 0.0, 1e-12);
}

// ---- The baseline update on a real network -----------------------------------------------------

std::vector<sim::SceneState> scenes(int count) {
  const sim::SimConfig config;
  const sim::TaskGenerator generator(config.task, config.world);
  std::vector<sim::SceneState> out;
  for (int i = 0; i < count; ++i)
    out.push_back(test_support::scene_of_task(generator.generate(3, i)));
  return out;
}

Model small_model(sim::ActionSpaceKind kind) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(kind, config.actions);
  NetworkConfig network;
  network.conv_channels = {8, 8};
  network.trunk_hidden = {32};
  return make_model(make_model_info(*space, ImageSpec{}, network), 4);
}

/// Runs `steps` Adam steps of the baseline loss (values towards 1.0) on a copy of `start` and
/// returns {value MSE after, mean KL(pi_start || pi_after)}.
std::pair<double, double> baseline_steps(const Model& start, double zeta, int steps) {
  Model model = copy_model(start);
  std::vector<sim::SceneState> states = scenes(6);
  std::vector<const sim::SceneState*> pointers;
  for (const sim::SceneState& s : states) pointers.push_back(&s);
  const EncodedBatch encoded = encode_states(pointers, model.info);
  const torch::Tensor target = torch::ones({6});
  NetworkOutput old_out;
  {
    at::NoGradGuard no_grad;
    old_out = model.net->forward(encoded.images, encoded.features);
  }
  PolicyDistribution old_policy = old_out.policy;
  if (old_policy.log_std.defined()) old_policy.log_std = old_policy.log_std.detach().clone();
  torch::optim::Adam adam(model.net->parameters(), torch::optim::AdamOptions(3e-3));
  for (int k = 0; k < steps; ++k) {
    const NetworkOutput out = model.net->forward(encoded.images, encoded.features);
    const loss::BaselineLoss l =
        loss::baseline_update_loss(out.value, target, kl_divergence(old_policy, out.policy), zeta);
    adam.zero_grad();
    l.total.backward();
    adam.step();
  }
  at::NoGradGuard no_grad;
  const NetworkOutput out = model.net->forward(encoded.images, encoded.features);
  return {loss::value_regression(out.value, target).item<double>(),
          kl_divergence(old_policy, out.policy).mean().item<double>()};
}

TEST(BaselineUpdate, TheKlTermHoldsThePolicyWhileTheValueLearns) {
  for (const sim::ActionSpaceKind kind :
       {sim::ActionSpaceKind::kContinuous, sim::ActionSpaceKind::kDiscrete}) {
    Model start = small_model(kind);
    {
      // A policy head as sensitive to the trunk as a trained one (the initial head is scaled by
      // 0.01, which would hide the trunk's drift).
      at::NoGradGuard no_grad;
      for (auto& p : start.net->named_parameters())
        if (p.key().rfind("policy.", 0) == 0) p.value().mul_(100.0);
    }
    const auto [mse_free, kl_free] = baseline_steps(start, 0.0, 40);
    const auto [mse_held, kl_held] = baseline_steps(start, 10.0, 40);
    SCOPED_TRACE(sim::to_string(kind));
    EXPECT_LT(mse_free, 0.2) << "the value head learns its target";
    EXPECT_LT(mse_held, 0.2) << "... also with the KL term";
    EXPECT_GT(kl_free, 0.0);
    EXPECT_LT(kl_held, 0.5 * kl_free) << "zeta KL keeps the policy nearer pi_old";
  }
}

// ---- Roll-outs --------------------------------------------------------------------------------

/// Episodes of at most 3 actions among 0-1 clutter objects, task seed 9, sample seed 21, one
/// worker: cheap enough to run several times per test.
PolicyRunOptions short_rollouts() {
  PolicyRunOptions options;
  options.sim.task.min_clutter = 0;
  options.sim.task.max_clutter = 1;
  options.sim.reward.max_actions = 3;
  options.task_seed = 9;
  options.seed = 21;
  options.threads = 1;
  return options;
}

TEST(PolicyRollouts, SameEpisodesWhateverTheWorkerCount) {
  set_inference_threads(1);
  const Model model = small_model(sim::ActionSpaceKind::kContinuous);
  const LearnedHeuristic policy(model);
  PolicyRunOptions options = short_rollouts();
  options.first_task = 4;
  options.tasks = 3;
  const std::vector<PolicyEpisode> one = run_policy_episodes(policy, options);
  options.threads = 2;
  const std::vector<PolicyEpisode> two = run_policy_episodes(policy, options);
  ASSERT_EQ(one.size(), 3U);
  ASSERT_EQ(two.size(), 3U);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(one[k].task_index, 4 + static_cast<int>(k));
    EXPECT_EQ(one[k].outcome, two[k].outcome);
    EXPECT_EQ(one[k].actions_taken, two[k].actions_taken);
    EXPECT_EQ(one[k].rewards, two[k].rewards);
    EXPECT_EQ(one[k].actions, two[k].actions);
    ASSERT_EQ(one[k].states.size(), static_cast<std::size_t>(one[k].actions_taken) + 1);
    EXPECT_EQ(one[k].states.back().gripper.x, two[k].states.back().gripper.x);
    for (const sim::ContinuousVector& u : one[k].actions)
      for (double x : u) EXPECT_TRUE(std::isfinite(x));
  }
  const PolicyEvaluation s = summarise_policy_episodes(one);
  EXPECT_EQ(s.tasks, 3);
  EXPECT_EQ(s.successes + s.drops + s.timeouts, 3);
}

TEST(PolicyRollouts, SharesOfProcessesInterleaveIntoTheWholeRun) {
  set_inference_threads(1);
  const Model model = small_model(sim::ActionSpaceKind::kContinuous);
  const LearnedHeuristic policy(model);
  PolicyRunOptions options = short_rollouts();
  options.tasks = 5;
  const std::vector<PolicyEpisode> whole = run_policy_episodes(policy, options);
  options.parts = 2;
  for (int part = 0; part < 2; ++part) {
    options.part = part;
    const std::vector<PolicyEpisode> share = run_policy_episodes(policy, options);
    ASSERT_EQ(share.size(), part == 0 ? 3U : 2U);
    for (std::size_t j = 0; j < share.size(); ++j) {
      const PolicyEpisode& w = whole[static_cast<std::size_t>(part) + 2 * j];
      EXPECT_EQ(share[j].task_index, w.task_index);
      EXPECT_EQ(share[j].actions_taken, w.actions_taken);
      EXPECT_EQ(share[j].rewards, w.rewards);
      EXPECT_EQ(share[j].actions, w.actions);
    }
  }
  options.part = 2;
  EXPECT_THROW(run_policy_episodes(policy, options), std::invalid_argument);
}

}  // namespace
}  // namespace rhp::heuristic
