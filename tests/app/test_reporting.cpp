// Reporting of `rhp eval`: statistics checked against values computed by hand from constructed
// episode records (efficiency over successes, Wilson interval, by object count, repeats), and the
// command-line options shared by the commands that run episodes.
#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <fstream>
#include <string>
#include <tuple>
#include <vector>

#include "rhp/app/cli_options.h"
#include "rhp/app/evaluation.h"

namespace rhp::app {
namespace {

EpisodeRecord record(sim::Outcome outcome, int objects, int actions) {
  EpisodeRecord e;
  e.outcome = outcome;
  e.objects = objects;
  e.actions = actions;
  e.efficiency = outcome == sim::Outcome::kSuccess ? static_cast<double>(objects) / actions : 0.0;
  return e;
}

/// Six episodes:            objects  actions  outcome   efficiency
///   0                         3        6     success     0.5
///   1                         2        8     success     0.25
///   2                         3       12     success     0.25
///   3                         3        4     dropped     -
///   4                         5       35     timeout     -
///   5                         5       10     success     0.5
std::vector<EpisodeRecord> six_episodes() {
  using sim::Outcome;
  return {record(Outcome::kSuccess, 3, 6),  record(Outcome::kSuccess, 2, 8),
          record(Outcome::kSuccess, 3, 12), record(Outcome::kDropped, 3, 4),
          record(Outcome::kTimeout, 5, 35), record(Outcome::kSuccess, 5, 10)};
}

TEST(Reporting, EfficiencyIsOverSuccessesWithThePopulationStd) {
  const EvalSummary s = summarise(six_episodes());
  EXPECT_EQ(s.tasks, 6);
  EXPECT_EQ(s.successes, 4);
  EXPECT_EQ(s.drops, 1);
  EXPECT_EQ(s.timeouts, 1);
  EXPECT_DOUBLE_EQ(s.success_rate, 4.0 / 6.0);
  // Successes only: (0.5 + 0.25 + 0.25 + 0.5) / 4 = 0.375 (with the failures as 0: 0.25).
  EXPECT_DOUBLE_EQ(s.action_efficiency_mean, 0.375);
  // Deviations +-0.125 each: population variance 4 * 0.015625 / 4 = 0.015625, std 0.125
  // (the sample std would be sqrt(0.0625 / 3) = 0.1443).
  EXPECT_DOUBLE_EQ(s.action_efficiency_std, 0.125);
  // Mean actions over all episodes: (6 + 8 + 12 + 4 + 35 + 10) / 6 = 12.5;
  // over successes: (6 + 8 + 12 + 10) / 4 = 9.
  EXPECT_DOUBLE_EQ(s.mean_actions, 12.5);
  EXPECT_DOUBLE_EQ(s.mean_actions_success, 9.0);
}

TEST(Reporting, NoSuccessesGiveZeroEfficiencyAndAFullLowerBound) {
  using sim::Outcome;
  const EvalSummary s =
      summarise({record(Outcome::kDropped, 2, 3), record(Outcome::kTimeout, 4, 35)});
  EXPECT_EQ(s.successes, 0);
  EXPECT_EQ(s.action_efficiency_mean, 0.0);
  EXPECT_EQ(s.action_efficiency_std, 0.0);
  EXPECT_EQ(s.mean_actions_success, 0.0);
  EXPECT_EQ(s.success_rate_ci95_low, 0.0);
  EXPECT_GT(s.success_rate_ci95_high, 0.0);
}

TEST(Reporting, WilsonIntervalMatchesHandComputedValues) {
  // 95 / 100, z = 1.96: p = 0.95, z^2 = 3.8416, denominator 1 + z^2/n = 1.038416;
  // centre = (p + z^2/(2n)) / 1.038416 = 0.969208 / 1.038416 = 0.9333523;
  // half width = z sqrt(p(1-p)/n + z^2/(4n^2)) / 1.038416
  //            = 1.96 sqrt(0.000475 + 0.00009604) / 1.038416 = 0.0451043;
  // interval [0.8882480, 0.9784566].
  auto [lo, hi] = wilson_interval(95, 100);
  EXPECT_NEAR(lo, 0.8882480, 1e-6);
  EXPECT_NEAR(hi, 0.9784566, 1e-6);
  // 0 / 10: centre = (0 + 0.19208) / 1.38416 = 0.1387701 = half width: [0, 0.2775402].
  std::tie(lo, hi) = wilson_interval(0, 10);
  EXPECT_NEAR(lo, 0.0, 1e-12);
  EXPECT_NEAR(hi, 0.2775402, 1e-6);
  // 10 / 10: the mirror image, [0.7224598, 1].
  std::tie(lo, hi) = wilson_interval(10, 10);
  EXPECT_NEAR(lo, 0.7224598, 1e-6);
  EXPECT_NEAR(hi, 1.0, 1e-12);
  // 1 / 2: symmetric about 0.5, half width 1.96 sqrt(0.125 + 0.9604/16) / 1.9208 = 0.4054714.
  std::tie(lo, hi) = wilson_interval(1, 2);
  EXPECT_NEAR(lo, 0.0945286, 1e-6);
  EXPECT_NEAR(hi, 0.9054714, 1e-6);
  // No trials: no information.
  std::tie(lo, hi) = wilson_interval(0, 0);
  EXPECT_EQ(lo, 0.0);
  EXPECT_EQ(hi, 1.0);
  // The summary carries it: 4 / 6 -> [0.2999883, 0.9032307].
  const EvalSummary s = summarise(six_episodes());
  EXPECT_NEAR(s.success_rate_ci95_low, 0.2999883, 1e-6);
  EXPECT_NEAR(s.success_rate_ci95_high, 0.9032307, 1e-6);
}

TEST(Reporting, GroupsByObjectCount) {
  const EvalSummary s = summarise(six_episodes());
  ASSERT_EQ(s.by_objects.size(), 3u);
  // 2 objects: episode 1 alone.
  EXPECT_EQ(s.by_objects[0].objects, 2);
  EXPECT_EQ(s.by_objects[0].tasks, 1);
  EXPECT_EQ(s.by_objects[0].successes, 1);
  EXPECT_DOUBLE_EQ(s.by_objects[0].success_rate, 1.0);
  EXPECT_DOUBLE_EQ(s.by_objects[0].mean_actions, 8.0);
  EXPECT_DOUBLE_EQ(s.by_objects[0].action_efficiency_mean, 0.25);
  // 3 objects: episodes 0, 2 (successes, 6 and 12 actions) and 3 (dropped after 4).
  EXPECT_EQ(s.by_objects[1].objects, 3);
  EXPECT_EQ(s.by_objects[1].tasks, 3);
  EXPECT_EQ(s.by_objects[1].successes, 2);
  EXPECT_DOUBLE_EQ(s.by_objects[1].success_rate, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.by_objects[1].mean_actions, 9.0);  // (6 + 12) / 2: the drop is excluded
  EXPECT_DOUBLE_EQ(s.by_objects[1].action_efficiency_mean, 0.375);
  // 5 objects: episode 4 (timeout) and 5 (success, 10 actions).
  EXPECT_EQ(s.by_objects[2].objects, 5);
  EXPECT_EQ(s.by_objects[2].tasks, 2);
  EXPECT_DOUBLE_EQ(s.by_objects[2].success_rate, 0.5);
  EXPECT_DOUBLE_EQ(s.by_objects[2].mean_actions, 10.0);
  EXPECT_DOUBLE_EQ(s.by_objects[2].action_efficiency_mean, 0.5);

  const nlohmann::json j = s.to_json();
  ASSERT_TRUE(j.at("by_objects").is_array());
  ASSERT_EQ(j.at("by_objects").size(), 3u);
  EXPECT_EQ(j["by_objects"][1]["objects"], 3);
  EXPECT_EQ(j["by_objects"][1]["tasks"], 3);
  EXPECT_DOUBLE_EQ(j["by_objects"][1]["mean_actions"].get<double>(), 9.0);
  EXPECT_DOUBLE_EQ(j["by_objects"][1]["action_efficiency_mean"].get<double>(), 0.375);
  ASSERT_EQ(j.at("success_rate_ci95").size(), 2u);
  EXPECT_DOUBLE_EQ(j["success_rate_ci95"][0].get<double>(), s.success_rate_ci95_low);
  EXPECT_DOUBLE_EQ(j["mean_actions_success"].get<double>(), 9.0);
  EXPECT_DOUBLE_EQ(j["mean_actions"].get<double>(), 12.5);
}

TEST(Reporting, RepeatsUseTheSampleStdAcrossConsecutiveGroups) {
  // Three repeats of two: {0, 1}, {2, 3}, {4, 5}.
  //   success rates 1, 0.5, 0.5: mean 2/3; deviations 1/3, -1/6, -1/6, squares sum 1/6,
  //   sample variance 1/12, std 0.2886751.
  //   efficiency means (0.5 + 0.25) / 2 = 0.375, 0.25, 0.5: mean 0.375; squares sum 0.03125,
  //   sample variance 0.015625, std 0.125.
  const EvalSummary s = summarise(six_episodes(), 3);
  EXPECT_EQ(s.repeats.k, 3);
  EXPECT_EQ(s.repeats.success_rates, (std::vector<double>{1.0, 0.5, 0.5}));
  EXPECT_EQ(s.repeats.action_efficiency_means, (std::vector<double>{0.375, 0.25, 0.5}));
  EXPECT_DOUBLE_EQ(s.repeats.success_rate_mean, 2.0 / 3.0);
  EXPECT_NEAR(s.repeats.success_rate_std, 0.28867513, 1e-8);
  EXPECT_DOUBLE_EQ(s.repeats.action_efficiency_mean_mean, 0.375);
  EXPECT_DOUBLE_EQ(s.repeats.action_efficiency_mean_std, 0.125);
  // The episode statistics stay pooled over all six.
  EXPECT_DOUBLE_EQ(s.action_efficiency_std, 0.125);
  EXPECT_DOUBLE_EQ(s.success_rate, 4.0 / 6.0);

  const nlohmann::json j = s.to_json().at("repeats");
  EXPECT_EQ(j.at("k"), 3);
  EXPECT_EQ(j.at("tasks_per_repeat"), 2);
  EXPECT_NEAR(j.at("success_rate_std").get<double>(), 0.28867513, 1e-8);
  EXPECT_DOUBLE_EQ(j.at("action_efficiency_mean_mean").get<double>(), 0.375);
  EXPECT_TRUE(j.contains("success_rate_mean"));
  EXPECT_TRUE(j.contains("action_efficiency_mean_std"));

  // Two repeats of three: rates 1 and 1/3; efficiency means 1/3 ((0.5+0.25+0.25)/3) and 0.5.
  const EvalSummary two = summarise(six_episodes(), 2);
  EXPECT_DOUBLE_EQ(two.repeats.success_rate_mean, 2.0 / 3.0);
  EXPECT_NEAR(two.repeats.success_rate_std, std::sqrt(2.0 * (1.0 / 3.0) * (1.0 / 3.0)), 1e-12);
  EXPECT_NEAR(two.repeats.action_efficiency_mean_mean, (1.0 / 3.0 + 0.5) / 2.0, 1e-12);
  // Six repeats of one: the dropped and the timed-out repeat have efficiency mean 0.
  const EvalSummary six = summarise(six_episodes(), 6);
  EXPECT_EQ(six.repeats.action_efficiency_means,
            (std::vector<double>{0.5, 0.25, 0.25, 0.0, 0.0, 0.5}));
  // One repeat: no spread.
  const EvalSummary one = summarise(six_episodes());
  EXPECT_EQ(one.repeats.k, 1);
  EXPECT_EQ(one.repeats.success_rate_std, 0.0);
  EXPECT_DOUBLE_EQ(one.repeats.success_rate_mean, one.success_rate);
  // Groups of unequal size are refused.
  EXPECT_THROW((void)summarise(six_episodes(), 4), std::invalid_argument);
  EXPECT_THROW((void)summarise(six_episodes(), 0), std::invalid_argument);
}

TEST(Reporting, SampleStd) {
  EXPECT_EQ(sample_std({}), 0.0);
  EXPECT_EQ(sample_std({3.0}), 0.0);
  EXPECT_DOUBLE_EQ(sample_std({1.0, 3.0}), std::sqrt(2.0));  // deviations +-1, 2 / (2 - 1)
}

TEST(Reporting, TextSummaryNamesBothActionMeans) {
  const std::string text = summarise(six_episodes(), 3).to_text();
  EXPECT_NE(text.find("12.500 over all episodes, 9.000 over successes"), std::string::npos) << text;
  EXPECT_NE(text.find("95% CI"), std::string::npos) << text;
  EXPECT_NE(text.find("over 3 repeats of 2 tasks"), std::string::npos) << text;
  EXPECT_NE(text.find("by object count"), std::string::npos) << text;
}

// --- command-line options -------------------------------------------------------------------

struct Parsed {
  TaskSetArgs task_set;
  int repeats = 1;
  std::string error;  ///< empty: parsed
};

Parsed parse(const std::string& line) {
  Parsed p;
  CLI::App app("test");
  add_task_set_options(app, p.task_set);
  add_repeats_option(app, p.repeats);
  try {
    app.parse(line, false);
  } catch (const CLI::ParseError& e) {
    p.error = e.what();
  }
  return p;
}

TEST(Reporting, ParsesObjectsProfileAndRepeats) {
  const Parsed p = parse("--objects 3 --task-profile sparse --repeats 4 --tasks 20");
  ASSERT_EQ(p.error, "");
  EXPECT_EQ(p.task_set.objects, 3);
  EXPECT_EQ(p.task_set.task_profile, "sparse");
  EXPECT_EQ(p.repeats, 4);
  EXPECT_EQ(p.task_set.tasks, 20);
  const Parsed defaults = parse("");
  ASSERT_EQ(defaults.error, "");
  EXPECT_EQ(defaults.task_set.objects, 0);
  EXPECT_EQ(defaults.task_set.task_profile, "");
  EXPECT_EQ(defaults.repeats, 1);
}

TEST(Reporting, RefusesBadValuesNamingFlagValueAndRange) {
  struct Case {
    const char* line;
    std::vector<const char*> expected;
  };
  const std::vector<Case> cases = {
      {"--objects 0", {"--objects", "'0'", "1..5"}},
      {"--objects 6", {"--objects", "'6'", "1..5"}},
      {"--objects three", {"--objects", "'three'", "1..5"}},
      {"--objects 2.5", {"--objects", "'2.5'", "1..5"}},
      {"--task-profile easy", {"--task-profile", "'easy'", "hard or sparse"}},
      {"--repeats 0", {"--repeats", "'0'", "1..100"}},
      {"--repeats 101", {"--repeats", "'101'", "1..100"}},
  };
  for (const Case& c : cases) {
    const Parsed p = parse(c.line);
    ASSERT_NE(p.error, "") << c.line << " was accepted";
    for (const char* part : c.expected)
      EXPECT_NE(p.error.find(part), std::string::npos) << c.line << ": " << p.error;
  }
}

TEST(Reporting, ObjectsFixesTheClutterCountAfterTheProfile) {
  TaskSetArgs args;
  args.objects = 4;
  args.task_profile = "sparse";
  const EvalOptions o = eval_options_for(args);
  EXPECT_EQ(o.sim.task.min_clutter, 3);
  EXPECT_EQ(o.sim.task.max_clutter, 3);
  EXPECT_EQ(o.sim.task.profile, sim::TaskProfile::kSparse);
  // The profile alone replaces the task section by that profile's defaults.
  args.objects = 0;
  const sim::TaskConfig sparse = sim::task_profile_defaults(sim::TaskProfile::kSparse);
  const EvalOptions profile_only = eval_options_for(args);
  EXPECT_EQ(profile_only.sim.task.profile, sim::TaskProfile::kSparse);
  EXPECT_EQ(profile_only.sim.task.min_clutter, sparse.min_clutter);
  EXPECT_EQ(profile_only.sim.task.max_clutter, sparse.max_clutter);
  // Out of range in code (not through the CLI): refused, naming the flag.
  args.objects = 9;
  try {
    (void)eval_options_for(args);
    FAIL() << "--objects 9 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--objects 9"), std::string::npos) << e.what();
  }
}

TEST(Reporting, TaskProfileFlagReplacesTheTaskSectionOfAConfigFile) {
  const std::string path = ::testing::TempDir() + "/sparse_task.yaml";
  {
    std::ofstream out(path);
    out << "task:\n  profile: sparse\n  region_radius: 0.05\n";
  }
  TaskSetArgs args;
  args.config = path;
  // The file alone: its profile and its own value.
  const EvalOptions file_only = eval_options_for(args);
  EXPECT_EQ(file_only.sim.task.profile, sim::TaskProfile::kSparse);
  EXPECT_DOUBLE_EQ(file_only.sim.task.region_radius, 0.05);
  // --task-profile wins over the file's task section, all of it.
  args.task_profile = "hard";
  const sim::TaskConfig hard = sim::task_profile_defaults(sim::TaskProfile::kHard);
  const EvalOptions flag = eval_options_for(args);
  EXPECT_EQ(flag.sim.task.profile, sim::TaskProfile::kHard);
  EXPECT_DOUBLE_EQ(flag.sim.task.region_radius, hard.region_radius);
  EXPECT_EQ(flag.sim.task.min_clutter, hard.min_clutter);
  // --objects applies last.
  args.objects = 2;
  const EvalOptions both = eval_options_for(args);
  EXPECT_EQ(both.sim.task.profile, sim::TaskProfile::kHard);
  EXPECT_EQ(both.sim.task.min_clutter, 1);
  EXPECT_EQ(both.sim.task.max_clutter, 1);
}

}  // namespace
}  // namespace rhp::app
