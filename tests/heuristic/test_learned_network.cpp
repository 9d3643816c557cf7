// The CNN+DNN, its inference path and LearnedHeuristic: shapes, the shared trunk, no autograd at
// inference, sampling against the policy's own distribution, and the determinism contract
// (same inputs, thread count and forward mode: same bits).
#include <ATen/core/grad_mode.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "rhp/heuristic/learned/inference.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/losses.h"
#include "rhp/heuristic/learned/network.h"
#include "rhp/sim/config.h"
#include "rhp/sim/task_generator.h"
#include "task_scene.h"

namespace rhp::heuristic {
namespace {

using sim::ActionSpaceKind;

/// A few distinct scenes: a generated task's objects with the gripper moved around.
std::vector<sim::SceneState> scenes(int count) {
  const sim::SimConfig config;
  const sim::TaskGenerator generator(config.task, config.world);
  std::vector<sim::SceneState> out;
  for (int i = 0; i < count; ++i) {
    const sim::Task task = generator.generate(7, i);
    sim::SceneState s = test_support::scene_of_task(task);
    s.gripper.yaw += 0.3 * i;
    out.push_back(s);
  }
  return out;
}

std::vector<const sim::SceneState*> pointers(const std::vector<sim::SceneState>& states) {
  std::vector<const sim::SceneState*> out;
  for (const sim::SceneState& s : states) out.push_back(&s);
  return out;
}

Model model_for(ActionSpaceKind kind, std::uint64_t seed = 1) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(kind, config.actions);
  return make_model(make_model_info(*space, ImageSpec{}), seed);
}

TEST(PolicyValueNet, OutputShapesForBothActionSpaces) {
  const std::vector<sim::SceneState> states = scenes(3);
  for (ActionSpaceKind kind : {ActionSpaceKind::kContinuous, ActionSpaceKind::kDiscrete}) {
    Model model = model_for(kind);
    const EncodedBatch batch = encode_states(pointers(states), model.info);
    EXPECT_EQ(batch.images.sizes(), (torch::IntArrayRef{3, 5, 64, 64}));
    EXPECT_EQ(batch.features.sizes(), (torch::IntArrayRef{3, 12}));
    const NetworkOutput out = model.net->forward(batch.images, batch.features);
    EXPECT_EQ(out.value.sizes(), (torch::IntArrayRef{3}));
    if (kind == ActionSpaceKind::kContinuous) {
      EXPECT_EQ(out.policy.mean.sizes(), (torch::IntArrayRef{3, 4}));
      ASSERT_EQ(out.policy.log_std.sizes(), (torch::IntArrayRef{4}));
      EXPECT_FLOAT_EQ(out.policy.log_std[2].item<float>(), -0.7f) << "initial_log_std";
    } else {
      const auto space = sim::make_action_space(kind, sim::SimConfig{}.actions);
      EXPECT_EQ(out.policy.logits.sizes(), (torch::IntArrayRef{3, space->primitive_count()}))
          << "one logit per primitive";
    }
    EXPECT_EQ(out.policy.entropy().sizes(), (torch::IntArrayRef{3}));
  }
}

TEST(PolicyValueNet, SeededInitialisationIsReproducible) {
  Model a = model_for(ActionSpaceKind::kContinuous, 5);
  Model b = model_for(ActionSpaceKind::kContinuous, 5);
  Model c = model_for(ActionSpaceKind::kContinuous, 6);
  const auto pb = b.net->named_parameters();
  const auto pc = c.net->named_parameters();
  bool any_differs = false;
  for (const auto& item : a.net->named_parameters()) {
    EXPECT_TRUE(torch::equal(item.value(), pb[item.key()])) << item.key();
    if (item.key() != "log_std" && item.key() != "policy.bias")
      any_differs |= !torch::equal(item.value(), pc[item.key()]);
  }
  EXPECT_TRUE(any_differs) << "another seed gives other weights";
}

TEST(PolicyValueNet, BothHeadsTrainTheSharedTrunk) {
  const std::vector<sim::SceneState> states = scenes(2);
  for (const char* head : {"policy", "value"}) {
    Model model = model_for(ActionSpaceKind::kContinuous);
    const EncodedBatch batch = encode_states(pointers(states), model.info);
    const NetworkOutput out = model.net->forward(batch.images, batch.features);
    const torch::Tensor loss = std::string(head) == "policy"
                                   ? -out.policy.log_prob(torch::ones({2, 4})).mean()
                                   : out.value.square().mean();
    loss.backward();
    const auto params = model.net->named_parameters();
    EXPECT_GT(params["conv0.weight"].grad().abs().sum().item<double>(), 0.0) << head;
    EXPECT_GT(params["fc0_maps.weight"].grad().abs().sum().item<double>(), 0.0) << head;
    EXPECT_GT(params["fc0_features.weight"].grad().abs().sum().item<double>(), 0.0) << head;
    EXPECT_GT(params["fc1.weight"].grad().abs().sum().item<double>(), 0.0) << head;
    const torch::Tensor other_head =
        std::string(head) == "policy" ? params["value.weight"] : params["policy.weight"];
    EXPECT_TRUE(!other_head.grad().defined() || other_head.grad().abs().sum().item<double>() == 0.0)
        << head << " loss does not reach the other head";
  }
}

TEST(InferenceEngine, RunsWithoutAutogradAndScalesValues) {
  Model model = model_for(ActionSpaceKind::kContinuous);
  const std::vector<sim::SceneState> states = scenes(4);
  InferenceEngine engine(model, ForwardMode::kBatched);
  const InferenceResult& r = engine.run(pointers(states));
  EXPECT_FALSE(r.mean.requires_grad());
  EXPECT_FALSE(r.value.requires_grad());
  EXPECT_FALSE(r.log_std.requires_grad()) << "detached from the parameter";
  EXPECT_TRUE(r.value.is_inference());
  EXPECT_EQ(r.rows, 4);
  EXPECT_EQ(r.intra_op_threads, inference_threads());
  // The same forward with autograd off, by hand, gives the same values; value_scale multiplies.
  const std::vector<float> plain(r.value.data_ptr<float>(), r.value.data_ptr<float>() + 4);
  model.info.normalisation.value_scale = 2.0;
  InferenceEngine scaled(model, ForwardMode::kBatched);
  const InferenceResult& s = scaled.run(pointers(states));
  for (int i = 0; i < 4; ++i) EXPECT_FLOAT_EQ(s.value[i].item<float>(), 2.0f * plain[i]);
  EXPECT_EQ(engine.run({}).rows, 0);
}

TEST(InferenceEngine, EncodingReusesItsBuffersForSmallerBatches) {
  const Model model = model_for(ActionSpaceKind::kContinuous);
  const std::vector<sim::SceneState> states = scenes(8);
  const std::vector<const sim::SceneState*> all = pointers(states);
  const std::vector<const sim::SceneState*> three(all.begin() + 2, all.begin() + 5);
  EncodedBatch reused;
  encode_states(all, model.info, reused);
  const float* storage = reused.image_storage.data_ptr<float>();
  encode_states(three, model.info, reused);
  EXPECT_EQ(reused.image_storage.data_ptr<float>(), storage) << "no new allocation";
  ASSERT_EQ(reused.images.size(0), 3);
  const EncodedBatch fresh = encode_states(three, model.info);
  EXPECT_TRUE(torch::equal(reused.images, fresh.images));
  EXPECT_TRUE(torch::equal(reused.features, fresh.features));
}

/// All outputs of one evaluate call as raw bytes of the doubles, for bit comparisons.
std::vector<double> flatten(const std::vector<sim::HeuristicOutput>& out) {
  std::vector<double> v;
  for (const sim::HeuristicOutput& o : out) {
    v.insert(v.end(), o.sample.raw.begin(), o.sample.raw.end());
    v.push_back(o.sample.log_prob);
    v.push_back(static_cast<double>(o.sample.primitive));
    v.push_back(o.sample.action.dx);
    v.push_back(o.sample.action.dy);
    v.push_back(o.sample.action.dyaw);
    v.push_back(o.value);
  }
  return v;
}

std::vector<double> evaluate_once(sim::Heuristic& h, const std::vector<sim::SceneState>& states,
                                  const sim::ActionSpace& space, std::uint64_t seed) {
  std::vector<sim::Rng> rngs;
  for (std::size_t i = 0; i < states.size(); ++i) rngs.push_back(sim::Rng::derive(seed, i));
  std::vector<sim::Rng*> rng_ptrs;
  for (sim::Rng& r : rngs) rng_ptrs.push_back(&r);
  std::vector<sim::HeuristicOutput> out;
  h.evaluate(pointers(states), space, rng_ptrs, out);
  EXPECT_EQ(out.size(), states.size());
  return flatten(out);
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

TEST(LearnedHeuristic, SameInputsThreadCountAndModeGiveIdenticalBits) {
  const sim::SimConfig config;
  const std::vector<sim::SceneState> states = scenes(8);
  for (ActionSpaceKind kind : {ActionSpaceKind::kContinuous, ActionSpaceKind::kDiscrete}) {
    const auto space = sim::make_action_space(kind, config.actions);
    const Model model = model_for(kind, 3);
    for (int threads : {1, 2}) {
      const ScopedInferenceThreads scoped(threads);
      for (ForwardMode mode : {ForwardMode::kBatched, ForwardMode::kPerState}) {
        LearnedHeuristic h(model, {mode, false});
        const std::vector<double> first = evaluate_once(h, states, *space, 11);
        EXPECT_TRUE(same_bits(first, evaluate_once(h, states, *space, 11)))
            << to_string(kind) << " threads " << threads << " " << to_string(mode);
        const std::unique_ptr<sim::Heuristic> copy = h.clone();
        EXPECT_TRUE(same_bits(first, evaluate_once(*copy, states, *space, 11))) << "clone";
        EXPECT_FALSE(same_bits(first, evaluate_once(h, states, *space, 12)))
            << "other Rngs, other samples";
      }
    }
  }
}

TEST(LearnedHeuristic, PerStateModeMakesARowIndependentOfItsBatch) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  const std::vector<sim::SceneState> states = scenes(8);
  LearnedHeuristic h(model_for(ActionSpaceKind::kContinuous, 4), {ForwardMode::kPerState, false});
  std::vector<sim::Rng> rngs;
  for (std::size_t i = 0; i < states.size(); ++i) rngs.push_back(sim::Rng::derive(9, i));
  std::vector<sim::Rng> rngs_copy = rngs;
  std::vector<sim::Rng*> all;
  for (sim::Rng& r : rngs) all.push_back(&r);
  std::vector<sim::HeuristicOutput> batch_out;
  h.evaluate(pointers(states), *space, all, batch_out);
  for (std::size_t i = 0; i < states.size(); ++i) {
    std::vector<sim::HeuristicOutput> alone;
    h.evaluate({&states[i]}, *space, {&rngs_copy[i]}, alone);
    EXPECT_TRUE(same_bits(flatten(alone), flatten({batch_out[i]}))) << "row " << i;
  }
}

/// A continuous model whose policy ignores the state: mean u = (0.2, -0.4, 0.5, 0), sigma 0.1.
Model constant_continuous_policy() {
  Model model = model_for(ActionSpaceKind::kContinuous);
  at::NoGradGuard no_grad;
  auto p = model.net->named_parameters();
  p["policy.weight"].zero_();
  p["policy.bias"].copy_(torch::tensor({0.2f, -0.4f, 0.5f, 0.0f}));
  p["log_std"].fill_(std::log(0.1f));
  return model;
}

TEST(LearnedHeuristic, ContinuousSamplesFollowTheScaledGaussianWithTheirDensity) {
  // Limits: dx, dy +-0.15 m, dyaw +-pi/4, jaw +-1; raw = half_range * u. Mean raw: (0.03, -0.06,
  // 0.3927, 0), std (0.015, 0.015, 0.0785, 0.1). Many draws from one forward (sample_policy), then
  // one evaluate() that must draw the same way.
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  const Model model = constant_continuous_policy();
  const std::vector<sim::SceneState> states = scenes(1);
  InferenceEngine engine(model, ForwardMode::kBatched);
  const InferenceResult& result = engine.run(pointers(states));
  sim::Rng rng(21);
  constexpr int kSamples = 20000;
  double sum_dx = 0.0;
  double sum_sq_dx = 0.0;
  double sum_dyaw = 0.0;
  sim::PolicySample last;
  for (int i = 0; i < kSamples; ++i) {
    last = sample_policy(result, 0, model.info, *space, rng, false);
    sum_dx += last.raw[0];
    sum_sq_dx += last.raw[0] * last.raw[0];
    sum_dyaw += last.raw[2];
  }
  const double mean_dx = sum_dx / kSamples;
  EXPECT_NEAR(mean_dx, 0.03, 0.0005);
  EXPECT_NEAR(std::sqrt(sum_sq_dx / kSamples - mean_dx * mean_dx), 0.015, 0.0005);
  EXPECT_NEAR(sum_dyaw / kSamples, 0.5 * M_PI / 4.0, 0.003);
  // Density of the last sample by hand: sum over d of log N(raw_d; mu_d, sigma_d^2) with the raw
  // units' mu = half u and sigma = half 0.1.
  const std::array<double, 4> half = {0.15, 0.15, M_PI / 4.0, 1.0};
  const std::array<double, 4> u = {0.2, -0.4, 0.5, 0.0};
  double expected = 0.0;
  for (std::size_t d = 0; d < 4; ++d) {
    const double mu = half[d] * u[d];
    const double sigma = half[d] * 0.1;
    const double z = (last.raw[d] - mu) / sigma;
    expected += -0.5 * z * z - std::log(sigma) - 0.5 * std::log(2.0 * M_PI);
  }
  EXPECT_NEAR(last.log_prob, expected, 1e-4);
  EXPECT_EQ(last.primitive, -1);
  EXPECT_EQ(last.action, space->from_vector(last.raw, nullptr));
  // evaluate() draws exactly like sample_policy from the same Rng state.
  LearnedHeuristic h(model);
  sim::Rng a(99);
  sim::Rng b(99);
  std::vector<sim::HeuristicOutput> out;
  h.evaluate({&states[0]}, *space, {&a}, out);
  const sim::PolicySample direct = sample_policy(result, 0, model.info, *space, b, false);
  EXPECT_EQ(out[0].sample.raw, direct.raw);
  EXPECT_EQ(out[0].sample.log_prob, direct.log_prob);
  // Greedy: the mean, no draws.
  LearnedHeuristic greedy(model, {ForwardMode::kBatched, true});
  greedy.evaluate({&states[0]}, *space, {&rng}, out);
  EXPECT_NEAR(out[0].sample.raw[0], 0.03, 1e-6);
  EXPECT_NEAR(out[0].sample.action.dyaw, M_PI / 8.0, 1e-6);
  EXPECT_EQ(out[0].sample.action.jaw, sim::JawCommand::kKeep);
}

TEST(LearnedHeuristic, DiscreteSamplesFollowTheSoftmaxWithTheirLogProbability) {
  // Policy bias: logits ln 4 for "forward" (0), ln 2 for "left" (2), ln 1 = 0 for the other n - 2:
  // p(forward) = 4/(n + 4), p(left) = 2/(n + 4), each other 1/(n + 4).
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kDiscrete, config.actions);
  const double total = space->primitive_count() + 4.0;
  const int last = space->primitive_count() - 1;
  Model model = model_for(ActionSpaceKind::kDiscrete);
  {
    at::NoGradGuard no_grad;
    auto p = model.net->named_parameters();
    p["policy.weight"].zero_();
    p["policy.bias"].zero_();
    p["policy.bias"][0].fill_(std::log(4.0f));
    p["policy.bias"][2].fill_(std::log(2.0f));
  }
  const std::vector<sim::SceneState> states = scenes(1);
  InferenceEngine engine(model, ForwardMode::kBatched);
  const InferenceResult& result = engine.run(pointers(states));
  sim::Rng rng(5);
  std::map<int, int> counts;
  constexpr int kSamples = 32000;
  for (int i = 0; i < kSamples; ++i) {
    const sim::PolicySample sample = sample_policy(result, 0, model.info, *space, rng, false);
    ++counts[sample.primitive];
    const double p = sample.primitive == 0   ? 4.0 / total
                     : sample.primitive == 2 ? 2.0 / total
                                             : 1.0 / total;
    ASSERT_NEAR(sample.log_prob, std::log(p), 1e-5);
    ASSERT_EQ(sample.action, space->primitive(sample.primitive));
  }
  std::vector<sim::HeuristicOutput> out;
  // Standard errors at 32000 draws are at most 0.0024 (p = 1/4); tolerances about 4 of them.
  EXPECT_NEAR(counts[0] / double(kSamples), 4.0 / total, 0.01);
  EXPECT_NEAR(counts[2] / double(kSamples), 2.0 / total, 0.0075);
  EXPECT_NEAR(counts[last] / double(kSamples), 1.0 / total, 0.006);
  LearnedHeuristic greedy(model, {ForwardMode::kBatched, true});
  greedy.evaluate({&states[0]}, *space, {&rng}, out);
  EXPECT_EQ(out[0].sample.primitive, 0);
}

// The sampling temperature: the same draws land T times as far from the mean, with the density
// of the widened Gaussian; discrete logits are divided by T (T = 2: p proportional to sqrt of
// the trained p); a temperature that is not a positive number is refused.
TEST(LearnedHeuristic, TemperatureWidensTheDistributionDrawnFromAndItsLogProbabilityFollows) {
  const sim::SimConfig config;
  const auto continuous = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  const Model gaussian = constant_continuous_policy();  // u mean (0.2, -0.4, 0.5, 0), std 0.1
  const std::vector<sim::SceneState> states = scenes(1);
  InferenceEngine engine(gaussian, ForwardMode::kBatched);
  const InferenceResult& result = engine.run(pointers(states));
  sim::Rng a(7);
  sim::Rng b(7);
  const sim::PolicySample plain = sample_policy(result, 0, gaussian.info, *continuous, a, false);
  const sim::PolicySample wide =
      sample_policy(result, 0, gaussian.info, *continuous, b, false, 2.0);
  const std::array<double, 4> half = {0.15, 0.15, M_PI / 4.0, 1.0};
  const std::array<double, 4> u = {0.2, -0.4, 0.5, 0.0};
  double expected = 0.0;
  for (std::size_t d = 0; d < 4; ++d) {
    const double mu = half[d] * u[d];
    EXPECT_NEAR(wide.raw[d] - mu, 2.0 * (plain.raw[d] - mu), 1e-6) << d;
    const double sigma = half[d] * 0.2;
    const double z = (wide.raw[d] - mu) / sigma;
    expected += -0.5 * z * z - std::log(sigma) - 0.5 * std::log(2.0 * M_PI);
  }
  EXPECT_NEAR(wide.log_prob, expected, 1e-4);
  EXPECT_THROW((void)sample_policy(result, 0, gaussian.info, *continuous, a, false, 0.0),
               std::invalid_argument);
  EXPECT_THROW((void)sample_policy(result, 0, gaussian.info, *continuous, a, false,
                                   std::numeric_limits<double>::quiet_NaN()),
               std::invalid_argument);

  const auto discrete = sim::make_action_space(ActionSpaceKind::kDiscrete, config.actions);
  Model softmax = model_for(ActionSpaceKind::kDiscrete);
  {
    at::NoGradGuard no_grad;
    auto p = softmax.net->named_parameters();
    p["policy.weight"].zero_();
    p["policy.bias"].zero_();
    p["policy.bias"][0].fill_(std::log(4.0f));  // T = 2: weight 2 against 1 for the others
  }
  InferenceEngine discrete_engine(softmax, ForwardMode::kBatched);
  const InferenceResult& logits = discrete_engine.run(pointers(states));
  const double total = discrete->primitive_count() + 1.0;  // 2 + (n - 1) * 1
  sim::Rng rng(3);
  int forward = 0;
  constexpr int kSamples = 20000;
  for (int i = 0; i < kSamples; ++i) {
    const sim::PolicySample s = sample_policy(logits, 0, softmax.info, *discrete, rng, false, 2.0);
    ASSERT_NEAR(s.log_prob, std::log((s.primitive == 0 ? 2.0 : 1.0) / total), 1e-5);
    forward += s.primitive == 0 ? 1 : 0;
  }
  EXPECT_NEAR(forward / double(kSamples), 2.0 / total, 0.008);
  // The greedy choice does not depend on the temperature.
  EXPECT_EQ(sample_policy(logits, 0, softmax.info, *discrete, rng, true, 5.0).primitive, 0);
}

TEST(LearnedHeuristic, RefusesAnotherActionSpace) {
  const sim::SimConfig config;
  const auto discrete = sim::make_action_space(ActionSpaceKind::kDiscrete, config.actions);
  LearnedHeuristic h(model_for(ActionSpaceKind::kContinuous));
  const std::vector<sim::SceneState> states = scenes(1);
  sim::Rng rng(1);
  std::vector<sim::HeuristicOutput> out;
  try {
    h.evaluate({&states[0]}, *discrete, {&rng}, out);
    FAIL() << "a continuous model evaluated a discrete space";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("continuous"), std::string::npos) << e.what();
  }
  EXPECT_EQ(h.name(), "learned");
}

TEST(InferenceThreads, CountIsProcessGlobalAndValidated) {
  const ScopedInferenceThreads scoped(2);
  EXPECT_EQ(inference_threads(), 2);
  EXPECT_THROW(set_inference_threads(0), std::invalid_argument);
  EXPECT_EQ(parse_forward_mode("per-state"), ForwardMode::kPerState);
  EXPECT_THROW(parse_forward_mode("gathered"), std::invalid_argument);
}

}  // namespace
}  // namespace rhp::heuristic
