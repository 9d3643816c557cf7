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

TEST(SimConfig, TheSimulatedGripperIsTheCellsGripper) {
  // The simulation's embedded gripper is the cell's description (config/cell.yaml `gripper:`).
  const SimConfig defaults;
  const GripperConfig from_cell =
      gripper_from_spec(config::load_gripper_spec(config::default_config_dir() + "/cell.yaml"));
  EXPECT_DOUBLE_EQ(defaults.world.gripper.jaw_open_gap, from_cell.jaw_open_gap);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.jaw_closed_gap, from_cell.jaw_closed_gap);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.jaw_speed, from_cell.jaw_speed);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.finger_length, from_cell.finger_length);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.finger_width, from_cell.finger_width);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.finger_height, from_cell.finger_height);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.grip_force, from_cell.grip_force);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.push_force, from_cell.push_force);
  EXPECT_DOUBLE_EQ(defaults.world.gripper.push_torque, from_cell.push_torque);
  SimConfig applied;
  applied.world.gripper.finger_clearance = 0.005;
  apply_cell_gripper(applied, std::string(RHP_TEST_DATA_DIR) + "/../../arm/data/arm_good.yaml");
  EXPECT_DOUBLE_EQ(applied.world.gripper.finger_clearance, 0.005) << "simulation-only field kept";
  EXPECT_DOUBLE_EQ(applied.world.gripper.jaw_open_gap, 0.08);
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

  const std::string long_step = load_error(data("bad_long_step.yaml"));
  EXPECT_NE(long_step.find("bad_long_step.yaml:3"), std::string::npos) << long_step;
  EXPECT_NE(long_step.find("actions.discrete_long_step"), std::string::npos) << long_step;
  EXPECT_NE(long_step.find("0.04"), std::string::npos) << long_step;
  EXPECT_NE(long_step.find("> discrete_step (0.05"), std::string::npos) << long_step;

  const std::string unknown = load_error(data("bad_unknown_key.yaml"));
  EXPECT_NE(unknown.find("reward.discont"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("unknown key"), std::string::npos) << unknown;

  const std::string type = load_error(data("bad_type.yaml"));
  EXPECT_NE(type.find("world.gripper.finger_clearance"), std::string::npos) << type;
  EXPECT_NE(type.find("'wide' is not a number"), std::string::npos) << type;

  const std::string moved = load_error(data("bad_moved_gripper_key.yaml"));
  EXPECT_NE(moved.find("bad_moved_gripper_key.yaml:4"), std::string::npos) << moved;
  EXPECT_NE(moved.find("world.gripper.jaw_open_gap"), std::string::npos) << moved;
  EXPECT_NE(moved.find("config/cell.yaml"), std::string::npos) << moved;

  const std::string syntax = load_error(data("bad_syntax.yaml"));
  EXPECT_NE(syntax.find("bad_syntax.yaml:"), std::string::npos) << syntax;
  EXPECT_NE(syntax.find("syntax"), std::string::npos) << syntax;

  EXPECT_NE(load_error(data("does_not_exist.yaml")).find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace rhp::sim
