#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "rhp/app/agents.h"
#include "rhp/app/evaluation.h"
#include "rhp/sim/task_generator.h"

namespace rhp::app {
namespace {

EvalOptions small_run(int threads) {
  EvalOptions options;
  options.tasks = 6;
  options.seed = 3;
  options.threads = threads;
  options.progress = false;
  return options;
}

TEST(Evaluation, SummaryIsConsistentWithItsEpisodes) {
  const EvalOptions options = small_run(2);
  const EvalSummary s = run_evaluation(options, make_agent_factory(AgentChoice{}, options.sim));
  ASSERT_EQ(s.tasks, 6);
  ASSERT_EQ(s.episodes.size(), 6u);
  EXPECT_EQ(s.successes + s.drops + s.timeouts, s.tasks);
  int actions = 0;
  for (const EpisodeRecord& e : s.episodes) {
    actions += e.actions;
    EXPECT_EQ(e.decision_ms.size(), static_cast<std::size_t>(e.actions));
    if (e.outcome == sim::Outcome::kSuccess)
      EXPECT_DOUBLE_EQ(e.efficiency, static_cast<double>(e.objects) / e.actions);
    else
      EXPECT_EQ(e.efficiency, 0.0);
    EXPECT_LE(e.actions, options.sim.reward.max_actions);
  }
  EXPECT_DOUBLE_EQ(s.mean_actions, actions / 6.0);
  EXPECT_DOUBLE_EQ(s.success_rate, s.successes / 6.0);
  const nlohmann::json j = s.to_json();
  for (const char* key :
       {"tasks", "successes", "success_rate", "action_efficiency_mean", "action_efficiency_std",
        "mean_actions", "drops", "timeouts", "decision_ms_p50", "decision_ms_p95"})
    EXPECT_TRUE(j.contains(key)) << key;
}

TEST(Evaluation, ADropNamesItsCause) {
  // A clutter object placed beyond the +x edge falls at the first action: an off-edge drop of
  // clutter, not of the target, and nothing tipped over on the table.
  EvalOptions options = small_run(1);
  sim::Task task = sim::TaskGenerator(options.sim.task, options.sim.world).generate(3, 0);
  sim::ObjectSpec off = task.objects.back();
  off.x = options.sim.world.table_size_x / 2.0 + 0.05;
  off.y = 0.0;
  task.objects.push_back(off);
  options.replay = {task};
  const EvalSummary s = run_evaluation(options, make_agent_factory(AgentChoice{}, options.sim));
  ASSERT_EQ(s.episodes.size(), 1U);
  const EpisodeRecord& e = s.episodes[0];
  ASSERT_EQ(e.outcome, sim::Outcome::kDropped);
  EXPECT_FALSE(e.target_dropped);
  EXPECT_GE(e.objects_off_edge, 1);
  EXPECT_EQ(e.objects_tipped, 0);
  EXPECT_EQ(s.drops, 1);
  EXPECT_EQ(s.drops_off_edge, 1);
  EXPECT_EQ(s.drops_tipped, 0);
  EXPECT_EQ(s.drops_target, 0);
  EXPECT_EQ(s.to_json().at("drop_causes").at("off_edge"), 1);
  EXPECT_NE(s.to_text().find("over an edge in 1"), std::string::npos) << s.to_text();
  // Episodes that do not drop name no cause.
  const EvalSummary clean =
      run_evaluation(small_run(2), make_agent_factory(AgentChoice{}, options.sim));
  for (const EpisodeRecord& r : clean.episodes) {
    if (r.outcome == sim::Outcome::kDropped) continue;
    EXPECT_TRUE(!r.target_dropped && r.objects_off_edge == 0 && r.objects_tipped == 0);
  }
}

TEST(Evaluation, ResultsDoNotDependOnTheThreadCount) {
  const EvalOptions one = small_run(1);
  const EvalOptions two = small_run(2);
  const EvalSummary a = run_evaluation(one, make_agent_factory(AgentChoice{}, one.sim));
  const EvalSummary b = run_evaluation(two, make_agent_factory(AgentChoice{}, two.sim));
  for (std::size_t i = 0; i < a.episodes.size(); ++i) {
    EXPECT_EQ(a.episodes[i].task, b.episodes[i].task);
    EXPECT_EQ(a.episodes[i].outcome, b.episodes[i].outcome) << i;
    EXPECT_EQ(a.episodes[i].actions, b.episodes[i].actions) << i;
  }
}

TEST(Evaluation, CsvRowsCarryTheTaskJsonForReplay) {
  const EvalOptions options = small_run(2);
  const EvalSummary s = run_evaluation(options, make_agent_factory(AgentChoice{}, options.sim));
  const std::string path = ::testing::TempDir() + "/episodes.csv";
  write_episode_csv(path, s.episodes);
  std::ifstream in(path);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("index,task_json,outcome", 0), 0u);
  std::string row;
  std::getline(in, row);
  const auto open = row.find('"');
  const auto close = row.rfind('"');
  std::string json = row.substr(open + 1, close - open - 1);
  std::string unquoted;
  for (std::size_t i = 0; i < json.size(); ++i) {
    unquoted += json[i];
    if (json[i] == '"' && i + 1 < json.size() && json[i + 1] == '"') ++i;
  }
  EXPECT_EQ(sim::task_from_json_text(unquoted), s.episodes[0].task);
}

TEST(Evaluation, BadChoicesAreRefusedWithAClearMessage) {
  const sim::SimConfig sim;
  AgentChoice choice;
  choice.heuristic = "no_such_model.pt";
  EXPECT_THROW(make_agent_factory(choice, sim), std::invalid_argument);
  choice = AgentChoice{};
  choice.planner = "mcts";
  EXPECT_THROW(make_agent_factory(choice, sim), std::invalid_argument);
  choice.planner = "rhp";
  choice.rollouts = 0;
  EXPECT_THROW(make_agent_factory(choice, sim), std::invalid_argument);
  EvalOptions options = small_run(1);
  options.tasks = 0;
  EXPECT_THROW(run_evaluation(options, make_agent_factory(AgentChoice{}, options.sim)),
               std::invalid_argument);
}

TEST(Evaluation, RhpAgentRunsEpisodesThroughTheSameHarness) {
  EvalOptions options = small_run(2);
  options.tasks = 2;
  AgentChoice choice;
  choice.planner = "rhp";
  choice.rollouts = 4;
  choice.horizon = 2;
  const EvalSummary s = run_evaluation(options, make_agent_factory(choice, options.sim));
  EXPECT_EQ(s.successes + s.drops + s.timeouts, 2);
  EXPECT_NE(s.agent.find("rhp"), std::string::npos) << s.agent;
  EXPECT_GT(s.decision_ms_p50, 0.0);
}

TEST(Evaluation, RepeatsRunDisjointConsecutiveTaskSets) {
  EvalOptions options = small_run(2);
  options.tasks = 2;
  options.repeats = 3;
  options.first_task_index = 5;
  const EvalSummary s = run_evaluation(options, make_agent_factory(AgentChoice{}, options.sim));
  ASSERT_EQ(s.tasks, 6);
  ASSERT_EQ(s.episodes.size(), 6u);
  // Repeat r holds tasks 5 + 2r and 6 + 2r, all of the same seed.
  for (int i = 0; i < 6; ++i) EXPECT_EQ(s.episodes[static_cast<std::size_t>(i)].task.index, 5 + i);
  EXPECT_EQ(s.repeats.k, 3);
  ASSERT_EQ(s.repeats.success_rates.size(), 3u);
  // The second repeat is exactly the run of its two tasks on their own.
  EvalOptions second = small_run(1);
  second.tasks = 2;
  second.first_task_index = 7;
  const EvalSummary alone = run_evaluation(second, make_agent_factory(AgentChoice{}, second.sim));
  EXPECT_EQ(alone.episodes[0].task, s.episodes[2].task);
  EXPECT_EQ(alone.episodes[1].actions, s.episodes[3].actions);
  EXPECT_DOUBLE_EQ(s.repeats.success_rates[1], alone.success_rate);
  EXPECT_DOUBLE_EQ(s.repeats.action_efficiency_means[1], alone.action_efficiency_mean);
  // Replaying a task file is one set: repeats are refused there.
  options.replay = {s.episodes[0].task};
  EXPECT_THROW(run_evaluation(options, make_agent_factory(AgentChoice{}, options.sim)),
               std::invalid_argument);
}

TEST(Evaluation, PercentileInterpolates) {
  EXPECT_DOUBLE_EQ(percentile({}, 50), 0.0);
  EXPECT_DOUBLE_EQ(percentile({3, 1, 2}, 50), 2.0);
  EXPECT_DOUBLE_EQ(percentile({0, 10}, 95), 9.5);
}

}  // namespace
}  // namespace rhp::app

namespace rhp::app {
namespace {

TEST(Evaluation, ReplaysTasksFromAFileAndNamesTheLineOfACorruptOne) {
  const sim::SimConfig sim;
  const sim::TaskGenerator generator(sim.task, sim.world);
  const std::string path = ::testing::TempDir() + "/tasks.jsonl";
  {
    std::ofstream out(path);
    out << "# two tasks\n"
        << sim::task_to_json_text(generator.generate(4, 2)) << "\n\n"
        << sim::task_to_json_text(generator.generate(4, 9)) << "\n";
  }
  const std::vector<sim::Task> tasks = read_task_file(path);
  ASSERT_EQ(tasks.size(), 2u);
  EXPECT_EQ(tasks[1], generator.generate(4, 9));
  EvalOptions options;
  options.replay = tasks;
  options.progress = false;
  const EvalSummary s = run_evaluation(options, make_agent_factory(AgentChoice{}, sim));
  ASSERT_EQ(s.tasks, 2);
  EXPECT_EQ(s.episodes[0].task.index, 2);
  {
    std::ofstream out(path, std::ios::app);
    out << "{\"seed\": 1, \"index\": 3}\n";
  }
  try {
    (void)read_task_file(path);
    FAIL() << "a corrupt line must be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("tasks.jsonl:5"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rhp::app
