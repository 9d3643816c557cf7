// The whole learning pipeline on a tiny task set: RRT demonstrations -> imitation learning ->
// PPO with the baseline update (two iterations) -> the resulting model loaded and evaluated on
// held-out tasks. Asserts the artefacts and invariants (files load, losses finite, a resume
// continues the iteration count and reproduces the uninterrupted run, a checkpoint of another
// configuration is refused, the ablation runs without the update), never a quality a tiny run
// cannot guarantee.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "rhp/heuristic/collect.h"
#include "rhp/heuristic/learned/imitation.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/model_file.h"
#include "rhp/heuristic/learned/ppo.h"

namespace rhp::heuristic {
namespace {

namespace fs = std::filesystem;

class PpoPipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("rhp_ppo_pipeline_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    set_inference_threads(1);
    // Lone targets (no clutter) and short episodes: the pipeline, not the task, is under test.
    sim_.task.min_clutter = 0;
    sim_.task.max_clutter = 0;
    sim_.reward.max_actions = 8;
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Demonstrations on three tasks and a small imitation model trained on them for 3 epochs.
  std::string imitation_model() {
    CollectOptions collect;
    collect.sim = sim_;
    collect.space = sim::ActionSpaceKind::kContinuous;
    collect.rrt.max_expansions = 400;
    collect.tasks = 3;
    collect.seed = 5;
    collect.threads = 2;
    collect.out_dir = (dir_ / "demos").string();
    const CollectSummary collected = run_collection(collect);
    EXPECT_GE(collected.solved, 1) << "lone targets are within the RRT's reach";
    const std::vector<Demonstration> demos =
        read_demo_directory(collect.out_dir, demo_file_info(collect.sim, collect.space));
    ImitationConfig il;
    il.epochs = 3;
    il.batch = 16;
    il.validation_share = 0.0;
    ImitationRun run;
    run.model_path = (dir_ / "il.model").string();
    run.network.conv_channels = {8, 8};
    run.network.trunk_hidden = {32};
    (void)train_imitation(demos, sim_, collect.space, il, run);
    return run.model_path;
  }

  static PpoConfig tiny_ppo(int iterations) {
    PpoConfig c;
    c.iterations = iterations;
    c.episodes_per_iteration = 3;
    c.epochs = 2;
    c.batch = 8;
    c.baseline_epochs = 1;
    c.eval_tasks = 2;
    c.threads = 2;
    return c;
  }

  sim::SimConfig sim_;
  fs::path dir_;
};

void expect_finite(const PpoIteration& i) {
  for (const double v :
       {i.surrogate, i.value_loss, i.entropy, i.kl, i.clip_fraction, i.baseline_value_before,
        i.baseline_value_after, i.baseline_kl, i.rollout_mean_return, i.eval_success_rate})
    EXPECT_TRUE(std::isfinite(v)) << "iteration " << i.iteration;
}

TEST_F(PpoPipelineTest, CollectImitatePpoResumeAndEvaluate) {
  const std::string init = imitation_model();
  PpoRun run;
  run.init_model = init;
  run.out_dir = (dir_ / "ppo").string();
  run.optimiser_threads = 1;
  int callbacks = 0;
  int started_at = 0;
  run.on_start = [&](int first_iteration, int iterations) {
    started_at = first_iteration;
    EXPECT_EQ(callbacks, 0) << "before any iteration";
    EXPECT_EQ(iterations, 2);
  };
  run.on_iteration = [&](const std::vector<PpoIteration>& history, int iterations) {
    ++callbacks;
    EXPECT_EQ(iterations, 2);
    EXPECT_EQ(history.back().iteration, callbacks);
  };
  const PpoResult first = train_ppo(sim_, tiny_ppo(2), run);
  EXPECT_EQ(callbacks, 2);
  EXPECT_EQ(started_at, 1);
  ASSERT_EQ(first.history.size(), 3U) << "the initial model's evaluation, then 2 iterations";
  EXPECT_EQ(first.history[0].iteration, 0);
  EXPECT_TRUE(first.history[0].evaluated);
  EXPECT_EQ(first.history[0].transitions, 0);
  for (std::size_t k = 1; k < first.history.size(); ++k) {
    const PpoIteration& i = first.history[k];
    EXPECT_EQ(i.iteration, static_cast<int>(k));
    EXPECT_EQ(i.episodes, 3);
    EXPECT_GE(i.transitions, 3) << "every episode takes at least one action";
    EXPECT_LE(i.transitions, 3 * 8) << "at most max_actions per episode";
    EXPECT_TRUE(i.evaluated) << "eval_every 1";
    EXPECT_GE(i.eval_success_rate, 0.0);
    EXPECT_LE(i.eval_success_rate, 1.0);
    EXPECT_GE(i.kl, 0.0);
    EXPECT_GE(i.baseline_kl, 0.0);
    EXPECT_GT(i.entropy, -10.0);
    expect_finite(i);
  }
  for (const std::string& f :
       {first.files.last_model, first.files.best_model, first.files.state, first.files.optimiser})
    EXPECT_TRUE(fs::exists(f)) << f;

  // The resulting models load for this configuration and evaluate on held-out tasks.
  const auto space = sim::make_action_space(sim::ActionSpaceKind::kContinuous, sim_.actions);
  const Model last = load_model(first.files.last_model, requirements_for(*space, ImageSpec{}));
  EXPECT_EQ(last.info.training.at("stage"), "ppo");
  EXPECT_EQ(last.info.training.at("iteration"), "2");
  EXPECT_EQ(last.info.training.at("ppo_baseline_update"), "true");
  (void)load_model(first.files.best_model, requirements_for(*space, ImageSpec{}));
  LearnedHeuristicOptions greedy;
  greedy.greedy = true;
  const LearnedHeuristic policy(first.files.best_model, requirements_for(*space, ImageSpec{}),
                                greedy);
  PolicyRunOptions eval;
  eval.sim = sim_;
  eval.task_seed = 31337;
  eval.tasks = 3;
  eval.record = false;
  const PolicyEvaluation evaluated = summarise_policy_episodes(run_policy_episodes(policy, eval));
  EXPECT_EQ(evaluated.tasks, 3);
  EXPECT_EQ(evaluated.successes + evaluated.drops + evaluated.timeouts, 3);

  // Resuming to 3 iterations continues the count from the checkpoint and keeps the history.
  PpoRun resume = run;
  resume.init_model.clear();
  resume.resume = true;
  callbacks = 2;
  resume.on_start = [&](int first_iteration, int) { started_at = first_iteration; };
  resume.on_iteration = [&](const std::vector<PpoIteration>& history, int) {
    ++callbacks;
    EXPECT_EQ(history.back().iteration, callbacks);
  };
  const PpoResult resumed = train_ppo(sim_, tiny_ppo(3), resume);
  EXPECT_TRUE(resumed.resumed);
  EXPECT_EQ(started_at, 3) << "the iteration after the checkpoint's";
  ASSERT_EQ(resumed.history.size(), 4U);
  EXPECT_EQ(resumed.history[2].surrogate, first.history[2].surrogate);
  EXPECT_EQ(resumed.history[3].iteration, 3);
  expect_finite(resumed.history[3]);

  // ... and draws exactly what an uninterrupted 3-iteration run draws.
  PpoRun straight = run;
  straight.out_dir = (dir_ / "ppo_straight").string();
  straight.on_iteration = nullptr;
  straight.on_start = nullptr;
  const PpoResult uninterrupted = train_ppo(sim_, tiny_ppo(3), straight);
  ASSERT_EQ(uninterrupted.history.size(), 4U);
  EXPECT_EQ(uninterrupted.history[3].transitions, resumed.history[3].transitions);
  EXPECT_EQ(uninterrupted.history[3].rollout_mean_return, resumed.history[3].rollout_mean_return);
  EXPECT_EQ(uninterrupted.history[3].surrogate, resumed.history[3].surrogate);
  EXPECT_EQ(uninterrupted.history[3].kl, resumed.history[3].kl);

  // A checkpoint written under another configuration identity is refused, naming the file.
  PpoConfig other = tiny_ppo(4);
  other.seed = 99;
  try {
    (void)train_ppo(sim_, other, resume);
    FAIL() << "a checkpoint of another seed resumed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("checkpoint.json"), std::string::npos) << e.what();
  }

  // Files that disagree on the iteration (a run stopped between writing the model and the
  // checkpoint's JSON) are refused instead of resuming with mismatched weights.
  {
    nlohmann::json state;
    {
      std::ifstream in(first.files.state);
      state = nlohmann::json::parse(in);
    }
    state["iteration"] = 2;
    std::ofstream(first.files.state, std::ios::trunc) << state.dump();
  }
  try {
    (void)train_ppo(sim_, tiny_ppo(4), resume);
    FAIL() << "a checkpoint at iteration 2 resumed with the weights of iteration 3";
  } catch (const ModelFileError& e) {
    EXPECT_NE(std::string(e.what()).find("stopped while writing"), std::string::npos) << e.what();
  }

  // The ablation: no baseline update, so nothing moves before the PPO phase (here with GAE
  // advantages, the estimator's other setting).
  PpoConfig ablation = tiny_ppo(1);
  ablation.baseline_update = false;
  ablation.advantage = AdvantageEstimator::kGae;
  PpoRun ablation_run = run;
  ablation_run.out_dir = (dir_ / "ppo_ablation").string();
  ablation_run.on_iteration = nullptr;
  ablation_run.on_start = nullptr;
  const PpoResult without = train_ppo(sim_, ablation, ablation_run);
  ASSERT_EQ(without.history.size(), 2U);
  EXPECT_EQ(without.history[1].baseline_kl, 0.0);
  EXPECT_EQ(without.history[1].baseline_value_after, without.history[1].baseline_value_before);
  EXPECT_EQ(without.history[1].transitions, first.history[1].transitions)
      << "the same seeds collect the same first batch with or without the update";
  expect_finite(without.history[1]);
}

}  // namespace
}  // namespace rhp::heuristic
