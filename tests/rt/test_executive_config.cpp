// The executive's and planner's YAML sections: the shipped cell file loads, good values land in
// the structs, bad ones are refused naming the key, the value and what is allowed.
#include <gtest/gtest.h>

#include <string>

#include "rhp/config/reader.h"
#include "rhp/rt/executive_config.h"

namespace rhp::rt {
namespace {

std::string data(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}

TEST(ExecutiveConfig, GoodFileLandsInTheStructs) {
  const ExecutiveSettings s = load_executive_settings(data("executive_good.yaml"));
  EXPECT_EQ(s.executive.lead_ns, 80'000'000);
  EXPECT_EQ(s.executive.replan_budget_ns, 250'000'000);
  EXPECT_EQ(s.executive.min_budget_ns, 15'000'000);
  EXPECT_EQ(s.executive.ask_ahead_budget_ns, 120'000'000);
  EXPECT_EQ(s.executive.poll_period_ns, 1'000'000);
  EXPECT_EQ(s.executive.max_candidates, 4);
  EXPECT_DOUBLE_EQ(s.table.table_in_cell.x, 0.1);
  EXPECT_DOUBLE_EQ(s.table.table_in_cell.y, -0.05);
  EXPECT_DOUBLE_EQ(s.table.table_in_cell.yaw, 0.5);
  EXPECT_EQ(s.planner.threads, 2);
  EXPECT_EQ(s.planner.torch_threads, 1);
  EXPECT_EQ(s.planner.cpus, (std::vector<int>{0, 2}));
  EXPECT_EQ(s.executive.cpus, s.planner.cpus);
}

TEST(ExecutiveConfig, TheShippedCellFileLoadsAndKeepsThePlannerOffTheControlCpu) {
  const std::string cell = config::default_config_dir() + "/cell.yaml";
  const ExecutiveSettings s = load_executive_settings(cell);
  const RtSettings control =
      read_rt_settings(config::Reader::load_file(cell).section("arm").section("rt"));
  for (const int cpu : s.planner.cpus) EXPECT_NE(cpu, control.cpu);
  EXPECT_GE(s.planner.threads, 1);
}

struct BadCase {
  const char* file;
  const char* key;   // the key path the message must name
  const char* says;  // and a piece of what it must say
};

class ExecutiveConfigBad : public ::testing::TestWithParam<BadCase> {};

TEST_P(ExecutiveConfigBad, IsRefusedWithKeyAndReason) {
  const BadCase& c = GetParam();
  try {
    (void)load_executive_settings(data(c.file));
    FAIL() << c.file << " was accepted";
  } catch (const config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(c.key), std::string::npos) << what;
    EXPECT_NE(what.find(c.says), std::string::npos) << what;
    EXPECT_NE(what.find(c.file), std::string::npos) << what;  // the source file is named
  }
}

INSTANTIATE_TEST_SUITE_P(
    Fixtures, ExecutiveConfigBad,
    ::testing::Values(BadCase{"bad_planner_cpus_rt_core.yaml", "planner.cpus", "arm.rt.cpu"},
                      BadCase{"bad_planner_cpus_twice.yaml", "planner.cpus", "listed twice"},
                      BadCase{"bad_planner_cpus_empty.yaml", "planner.cpus", "at least one"},
                      BadCase{"bad_planner_threads.yaml", "planner.threads", "64"},
                      BadCase{"bad_executive_lead.yaml", "executive.lead_ms", "-5"},
                      BadCase{"bad_executive_min_budget.yaml", "executive.min_budget_ms",
                              "replan_budget_ms"},
                      BadCase{"bad_executive_ask_ahead_budget.yaml",
                              "executive.ask_ahead_budget_ms", "min_budget_ms"},
                      BadCase{"bad_executive_unknown_key.yaml", "lead_s", "unknown"}));

}  // namespace
}  // namespace rhp::rt
