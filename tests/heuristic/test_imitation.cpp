// The pipeline end to end on a tiny task set: RRT collection into a directory (resumable), then
// imitation learning on it (the training loss falls, the best model loads and runs, a checkpoint
// resumes). Asserts no quality the tiny set cannot give.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "rhp/heuristic/collect.h"
#include "rhp/heuristic/learned/imitation.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/model_file.h"
#include "rhp/sim/task_generator.h"

namespace rhp::heuristic {
namespace {

namespace fs = std::filesystem;

class PipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("rhp_pipeline_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    set_inference_threads(1);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Three lone-target tasks (hard profile without clutter), perturbed execution.
  static CollectOptions tiny_collection(sim::ActionSpaceKind space, const std::string& out) {
    CollectOptions o;
    o.sim.task.min_clutter = 0;
    o.sim.task.max_clutter = 0;
    o.space = space;
    o.rrt.max_expansions = 400;
    o.tasks = 3;
    o.seed = 5;
    o.threads = 2;
    o.shard_size = 2;
    o.out_dir = out;
    return o;
  }

  static ImitationRun tiny_run(const std::string& model) {
    ImitationRun run;
    run.model_path = model;
    run.network.conv_channels = {8, 8};
    run.network.trunk_hidden = {32};
    return run;
  }

  fs::path dir_;
};

TEST_F(PipelineTest, CollectsResumesAndLearnsByImitation) {
  const std::string demos_dir = (dir_ / "demos").string();
  const CollectOptions options = tiny_collection(sim::ActionSpaceKind::kContinuous, demos_dir);
  int last_done = -1;
  int calls = 0;
  const CollectSummary first = run_collection(options, [&](int done, int pending, int) {
    EXPECT_EQ(pending, 3);
    EXPECT_EQ(done, last_done + 1) << "once at the start, then once per task";
    last_done = done;
    ++calls;
  });
  EXPECT_EQ(last_done, 3);
  EXPECT_EQ(calls, 4);
  EXPECT_EQ(first.tasks, 3);
  EXPECT_EQ(first.tasks_this_run, 3);
  EXPECT_EQ(first.files.size(), 2U) << "3 tasks in shards of 2";
  ASSERT_GE(first.solved, 1) << "lone targets are within the RRT's reach";
  EXPECT_TRUE(fs::exists(fs::path(demos_dir) / "collect_summary.json"));

  // A second run finds every task in the directory and plans none.
  const CollectSummary again = run_collection(options);
  EXPECT_EQ(again.tasks_this_run, 0);
  EXPECT_EQ(again.skipped, 3);
  EXPECT_EQ(again.solved, first.solved);
  EXPECT_EQ(again.median_task_s, first.median_task_s);

  const std::vector<Demonstration> demos =
      read_demo_directory(demos_dir, demo_file_info(options.sim, options.space));
  ASSERT_EQ(demos.size(), 3U);
  for (const Demonstration& d : demos) {
    EXPECT_EQ(d.task_seed, 5U);
    // The task recorded is the perturbed world the demonstration was planned in.
    EXPECT_EQ(d.task, collection_task(options.sim, 5, d.task_index));
    if (d.solved) {
      EXPECT_GT(d.steps.back().reward, 0.0) << "a solved demonstration ends at the goal";
    }
  }

  ImitationConfig config;
  config.epochs = 8;
  config.batch = 16;
  config.lr = 2e-3;
  config.validation_share = 0.0;
  config.patience = 100;
  const std::string model_path = (dir_ / "il.model").string();
  const ImitationResult result =
      train_imitation(demos, options.sim, options.space, config, tiny_run(model_path));
  ASSERT_EQ(result.history.size(), 8U);
  EXPECT_EQ(result.val_steps, 0);
  EXPECT_GT(result.train_steps, 0);
  EXPECT_LT(result.history.back().train_loss, result.history.front().train_loss)
      << "a few epochs on a tiny set lower its training loss";
  EXPECT_GE(result.best_epoch, 2);

  const auto space = sim::make_action_space(options.space, options.sim.actions);
  const Model model = load_model(model_path, requirements_for(*space, ImageSpec{}));
  EXPECT_EQ(model.info.training.at("stage"), "imitation");
  EXPECT_EQ(model.info.normalisation.feature_mean.size(),
            static_cast<std::size_t>(state_feature_count()));
  LearnedHeuristic heuristic(model_path, requirements_for(*space, ImageSpec{}));
  const Demonstration* solved = nullptr;
  for (const Demonstration& d : demos)
    if (d.solved) solved = &d;
  ASSERT_NE(solved, nullptr);
  sim::Rng rng(1);
  std::vector<sim::HeuristicOutput> out;
  heuristic.evaluate({&solved->steps.front().state}, *space, {&rng}, out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_TRUE(std::isfinite(out[0].value));

  // The checkpoint resumes: the history continues where it ended.
  ImitationConfig longer = config;
  longer.epochs = 10;
  ImitationRun resume = tiny_run(model_path);
  resume.resume = true;
  const ImitationResult resumed =
      train_imitation(demos, options.sim, options.space, longer, resume);
  EXPECT_TRUE(resumed.resumed);
  ASSERT_EQ(resumed.history.size(), 10U);
  EXPECT_EQ(resumed.history[7].train_loss, result.history[7].train_loss);
  EXPECT_EQ(resumed.history[9].epoch, 10);
}

TEST_F(PipelineTest, DiscreteDemonstrationsTrainWithAValidationSplitByTask) {
  const std::string demos_dir = (dir_ / "demos").string();
  const CollectOptions options = tiny_collection(sim::ActionSpaceKind::kDiscrete, demos_dir);
  const CollectSummary summary = run_collection(options);
  const std::vector<Demonstration> demos =
      read_demo_directory(demos_dir, demo_file_info(options.sim, options.space));
  // Seed 5 gives the RRT two or more solved lone targets: a split needs two.
  ASSERT_GE(summary.solved, 2) << "needs two solved tasks for a split";
  ImitationConfig config;
  config.epochs = 3;
  config.batch = 16;
  config.validation_share = 0.3;
  const ImitationResult result = train_imitation(demos, options.sim, options.space, config,
                                                 tiny_run((dir_ / "d.model").string()));
  EXPECT_EQ(result.val_tasks, 1);
  EXPECT_EQ(result.train_tasks, summary.solved - 1);
  EXPECT_GT(result.val_steps, 0);
  for (const ImitationEpoch& e : result.history) EXPECT_GT(e.val_loss, 0.0);
  // Demonstrations of the other space are refused, named.
  EXPECT_THROW(train_imitation(demos, options.sim, sim::ActionSpaceKind::kContinuous, config,
                               tiny_run((dir_ / "c.model").string())),
               std::invalid_argument);
}

TEST_F(PipelineTest, FailedTeacherEpisodesTrainTheValueOnly) {
  // An RHP teacher's episodes: solved ones, and (at most one action per episode: every one times
  // out) failed ones that keep their steps.
  CollectOptions options = tiny_collection(sim::ActionSpaceKind::kContinuous, "");
  options.demonstrator = Demonstrator::kRhp;
  options.rhp.rollouts = 4;
  options.out_dir = (dir_ / "solved").string();
  const CollectSummary solved = run_collection(options);
  ASSERT_GE(solved.solved, 1);
  CollectOptions failing = options;
  failing.sim.reward.max_actions = 1;
  failing.seed = 6;
  failing.out_dir = (dir_ / "failed").string();
  EXPECT_EQ(run_collection(failing).solved, 0);
  const DemoFileInfo info = demo_file_info(options.sim, options.space);
  std::vector<Demonstration> demos = read_demo_directory(options.out_dir, info);
  const std::vector<Demonstration> failed = read_demo_directory(failing.out_dir, info);
  ASSERT_EQ(failed.size(), 3U);
  for (const Demonstration& d : failed) {
    EXPECT_FALSE(d.solved);
    ASSERT_EQ(d.steps.size(), 1U) << "the episode's one step is kept";
    EXPECT_NE(d.final_state.gripper.x, d.steps[0].state.gripper.x) << "the state after it";
  }

  ImitationConfig config;
  config.epochs = 2;
  config.batch = 8;
  config.validation_share = 0.0;
  // Failed episodes alone teach no policy: refused.
  EXPECT_THROW(train_imitation(failed, options.sim, options.space, config,
                               tiny_run((dir_ / "none.model").string())),
               std::invalid_argument);
  int tasks_with_steps = 0;
  int steps = 0;
  for (const Demonstration& d : demos) {
    tasks_with_steps += d.steps.empty() ? 0 : 1;
    steps += static_cast<int>(d.steps.size());
  }
  for (const Demonstration& d : failed) demos.push_back(d);
  const std::string model_path = (dir_ / "mixed.model").string();
  const ImitationResult result =
      train_imitation(demos, options.sim, options.space, config, tiny_run(model_path));
  EXPECT_EQ(result.train_tasks, tasks_with_steps + 3) << "failed episodes are training tasks";
  EXPECT_EQ(result.train_steps, steps + 3);
  const auto space = sim::make_action_space(options.space, options.sim.actions);
  const Model model = load_model(model_path, requirements_for(*space, ImageSpec{}));
  EXPECT_EQ(model.info.training.at("value_only_tasks"),
            std::to_string(3 + tasks_with_steps - solved.solved));

  // The records' order (files, directories) does not change the model.
  std::vector<Demonstration> reversed(demos.rbegin(), demos.rend());
  const ImitationResult again = train_imitation(reversed, options.sim, options.space, config,
                                                tiny_run((dir_ / "reversed.model").string()));
  ASSERT_EQ(again.history.size(), result.history.size());
  for (std::size_t e = 0; e < result.history.size(); ++e)
    EXPECT_EQ(again.history[e].train_loss, result.history[e].train_loss) << "epoch " << e + 1;

  // Weight 0 leaves failed episodes out altogether.
  ImitationConfig without = config;
  without.failed_value_weight = 0.0;
  const ImitationResult solved_only = train_imitation(demos, options.sim, options.space, without,
                                                      tiny_run((dir_ / "solved.model").string()));
  EXPECT_EQ(solved_only.train_tasks, solved.solved);
  EXPECT_EQ(load_model((dir_ / "solved.model").string(), requirements_for(*space, ImageSpec{}))
                .info.training.at("value_only_tasks"),
            "0");
}

}  // namespace
}  // namespace rhp::heuristic
