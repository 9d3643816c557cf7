// `--heuristic MODEL`: a model file drives the policy alone and RHP through the evaluation
// harness; a model of another action space, or a missing file, is refused before threads start.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "rhp/app/agents.h"
#include "rhp/app/evaluation.h"
#include "rhp/heuristic/learned/model_file.h"

namespace rhp::app {
namespace {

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
  EvalOptions options;
  options.space = sim::ActionSpaceKind::kDiscrete;
  options.tasks = 2;
  options.seed = 4;
  options.threads = 2;
  options.progress = false;
  options.sim.reward.max_actions = 4;  // an untrained network: only the wiring is under test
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

}  // namespace
}  // namespace rhp::app
