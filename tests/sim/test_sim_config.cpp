#include <gtest/gtest.h>

#include "rhp/config/reader.h"
#include "rhp/sim/config.h"

namespace rhp::sim {
namespace {

std::string data(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}

std::string load_error(const std::string& path) {
  try {
    (void)load_sim_config_file(path);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(SimConfig, ShippedFileEqualsTheEmbeddedDefaults) {
  const SimConfig file = load_sim_config_file(config::default_config_dir() + "/sim.yaml");
  const SimConfig defaults;
  EXPECT_DOUBLE_EQ(file.world.step_s, defaults.world.step_s);
  EXPECT_DOUBLE_EQ(file.world.max_linear_speed, defaults.world.max_linear_speed);
  EXPECT_DOUBLE_EQ(file.world.gripper.jaw_open_gap, defaults.world.gripper.jaw_open_gap);
  EXPECT_DOUBLE_EQ(file.world.contact_cfm, defaults.world.contact_cfm);
  EXPECT_EQ(file.task.max_clutter, defaults.task.max_clutter);
  EXPECT_DOUBLE_EQ(file.task.gripper_clearance, defaults.task.gripper_clearance);
  EXPECT_DOUBLE_EQ(file.reward.discount, defaults.reward.discount);
  EXPECT_EQ(file.reward.max_actions, defaults.reward.max_actions);
  EXPECT_NEAR(file.actions.discrete_turn, defaults.actions.discrete_turn, 1e-9);
}

TEST(SimConfig, PartialFileOverridesOnlyItsKeys) {
  const SimConfig c = load_sim_config_file(data("good_partial.yaml"));
  EXPECT_EQ(c.reward.max_actions, 20);
  EXPECT_DOUBLE_EQ(c.actions.discrete_step, 0.04);
  EXPECT_DOUBLE_EQ(c.world.step_s, SimConfig{}.world.step_s);
}

TEST(SimConfig, BadFixturesAreRefusedWithKeyValueAndRange) {
  const std::string step = load_error(data("bad_step.yaml"));
  EXPECT_NE(step.find("bad_step.yaml:2"), std::string::npos) << step;
  EXPECT_NE(step.find("world.step_s"), std::string::npos) << step;
  EXPECT_NE(step.find("0.5"), std::string::npos) << step;
  EXPECT_NE(step.find("[0.0005, 0.02]"), std::string::npos) << step;

  const std::string order = load_error(data("bad_clutter_order.yaml"));
  EXPECT_NE(order.find("task.max_clutter"), std::string::npos) << order;
  EXPECT_NE(order.find("min_clutter"), std::string::npos) << order;

  const std::string unknown = load_error(data("bad_unknown_key.yaml"));
  EXPECT_NE(unknown.find("reward.discont"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("unknown key"), std::string::npos) << unknown;

  const std::string type = load_error(data("bad_type.yaml"));
  EXPECT_NE(type.find("world.gripper.jaw_open_gap"), std::string::npos) << type;
  EXPECT_NE(type.find("'wide' is not a number"), std::string::npos) << type;

  const std::string syntax = load_error(data("bad_syntax.yaml"));
  EXPECT_NE(syntax.find("bad_syntax.yaml:"), std::string::npos) << syntax;
  EXPECT_NE(syntax.find("syntax"), std::string::npos) << syntax;

  EXPECT_NE(load_error(data("does_not_exist.yaml")).find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace rhp::sim
