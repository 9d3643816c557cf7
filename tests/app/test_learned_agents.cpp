// `--heuristic MODEL`: a model file drives the policy alone and RHP through the evaluation
// harness; a model of another action space, or a missing file, is refused before threads start.
// `--heuristic default` names the shipped model of the action space, and the shipped models load
// and decide.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include "rhp/app/agents.h"
#include "rhp/app/evaluation.h"
#include "rhp/heuristic/default_models.h"
#include "rhp/heuristic/learned/model_file.h"

namespace rhp::app {
namespace {

/// `tasks` episodes of task seed `seed` in `space`, at most `max_actions` actions each, on
/// `threads` workers, without a progress line.
EvalOptions short_episodes(sim::ActionSpaceKind space, int tasks, std::uint64_t seed, int threads,
                           int max_actions) {
  EvalOptions options;
  options.space = space;
  options.tasks = tasks;
  options.seed = seed;
  options.threads = threads;
  options.progress = false;
  options.sim.reward.max_actions = max_actions;
  return options;
}

class LearnedAgentsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("rhp_learned_agents_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    const auto space = sim::make_action_space(sim::ActionSpaceKind::kDiscrete, sim_.actions);
    heuristic::NetworkConfig network;
    network.conv_channels = {8, 8};
    network.trunk_hidden = {16};
    model_path_ = (dir_ / "discrete.model").string();
    heuristic::save_model(
        heuristic::make_model(heuristic::make_model_info(*space, heuristic::ImageSpec{}, network),
                              3),
        model_path_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  sim::SimConfig sim_;
  std::filesystem::path dir_;
  std::string model_path_;
};

TEST_F(LearnedAgentsTest, AModelFileRunsThePolicyAloneAndInsideRhp) {
  // An untrained network: only the wiring is under test.
  const EvalOptions options = short_episodes(sim::ActionSpaceKind::kDiscrete, 2, 4, 2, 4);
  AgentChoice choice;
  choice.heuristic = model_path_;
  choice.action_space = sim::ActionSpaceKind::kDiscrete;
  for (const std::string planner : {"none", "rhp"}) {
    choice.planner = planner;
    choice.rollouts = 2;
    choice.horizon = 2;
    const EvalSummary s = run_evaluation(options, make_agent_factory(choice, options.sim));
    ASSERT_EQ(s.episodes.size(), 2U) << planner;
    EXPECT_EQ(s.agent.rfind("learned", 0), 0U) << s.agent;
    for (const EpisodeRecord& e : s.episodes) EXPECT_GE(e.actions, 1) << planner;
  }
}

TEST_F(LearnedAgentsTest, AModelOfAnotherSpaceOrAMissingFileIsRefusedNamingTheFile) {
  AgentChoice choice;
  choice.heuristic = model_path_;
  choice.action_space = sim::ActionSpaceKind::kContinuous;
  try {
    (void)make_agent_factory(choice, sim_);
    FAIL() << "a discrete model accepted for the continuous space";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(model_path_), std::string::npos) << what;
    EXPECT_NE(what.find("action_space: expected continuous, found discrete"), std::string::npos)
        << what;
  }
  choice.heuristic = (dir_ / "missing.model").string();
  EXPECT_THROW((void)make_agent_factory(choice, sim_), std::invalid_argument);
}

/// Sets an environment variable for one scope and restores what was there.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_.has_value())
      ::setenv(name_, old_->c_str(), 1);
    else
      ::unsetenv(name_);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

TEST_F(LearnedAgentsTest, DefaultNamesTheModelOfTheRunningActionSpace) {
  const ScopedEnv env("RHP_MODEL_DIR", dir_.string());  // holds discrete.model only
  EXPECT_EQ(heuristic::default_model_path(sim::ActionSpaceKind::kDiscrete), model_path_);
  EXPECT_EQ(heuristic::resolve_model_choice("default", sim::ActionSpaceKind::kContinuous),
            (dir_ / "continuous.model").string());
  EXPECT_EQ(heuristic::resolve_model_choice("scripted", sim::ActionSpaceKind::kDiscrete),
            "scripted");
  EXPECT_EQ(
      make_heuristic("default", sim_, sim::ActionSpaceKind::kDiscrete)->name().rfind("learned", 0),
      0U);
  try {
    (void)make_heuristic("default", sim_, sim::ActionSpaceKind::kContinuous);
    FAIL() << "a missing shipped model accepted";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("--heuristic default"), std::string::npos) << what;
    EXPECT_NE(what.find((dir_ / "continuous.model").string()), std::string::npos) << what;
    EXPECT_NE(what.find("tools/train_models.sh"), std::string::npos) << what;
  }
}

// The models in heuristic/models: each loads for its own action space (and is refused for the
// other), and drives a short episode of the policy alone and of RHP through the harness.
TEST(ShippedModels, EachLoadsForItsActionSpaceAndDecides) {
  const sim::SimConfig sim;
  for (const sim::ActionSpaceKind space :
       {sim::ActionSpaceKind::kContinuous, sim::ActionSpaceKind::kDiscrete}) {
    const std::string path = heuristic::default_model_path(space);
    SCOPED_TRACE(path);
    ASSERT_TRUE(std::filesystem::is_regular_file(path)) << "no shipped model";
    const sim::ActionSpaceKind other = space == sim::ActionSpaceKind::kContinuous
                                           ? sim::ActionSpaceKind::kDiscrete
                                           : sim::ActionSpaceKind::kContinuous;
    EXPECT_THROW((void)make_heuristic(path, sim, other), std::invalid_argument);
    const EvalOptions options = short_episodes(space, 1, 9, 1, 3);
    AgentChoice choice;
    choice.heuristic = "default";
    choice.action_space = space;
    for (const std::string planner : {"none", "rhp"}) {
      choice.planner = planner;
      choice.rollouts = 2;
      choice.horizon = 2;
      const EvalSummary s = run_evaluation(options, make_agent_factory(choice, options.sim));
      ASSERT_EQ(s.episodes.size(), 1U) << planner;
      EXPECT_GE(s.episodes[0].actions, 1) << planner;
      EXPECT_LE(s.episodes[0].actions, 3) << planner;
    }
  }
}

}  // namespace
}  // namespace rhp::app
