#include <gtest/gtest.h>

#include <string>

#include "rhp/config/gripper.h"

namespace rhp::config {
namespace {

std::string data(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}

std::string load_error(const std::string& path) {
  try {
    (void)load_gripper_spec(path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(GripperSpec, TheCellFileIsTheEmbeddedDescription) {
  // The embedded defaults are the shipped cell's gripper: the simulation's embedded defaults and
  // the arm read the same description.
  const GripperSpec cell = load_gripper_spec(default_config_dir() + "/cell.yaml");
  EXPECT_EQ(cell, GripperSpec{});
  EXPECT_DOUBLE_EQ(cell.jaw_open_m, 0.08);
}

TEST(GripperSpec, BadFilesAreRefusedWithKeyValueAndRange) {
  const std::string order = load_error(data("bad_gripper_order.yaml"));
  EXPECT_NE(order.find("gripper.jaw_closed_m"), std::string::npos) << order;
  EXPECT_NE(order.find("jaw_open_m"), std::string::npos) << order;

  const std::string force = load_error(data("bad_gripper_force.yaml"));
  EXPECT_NE(force.find("bad_gripper_force.yaml:9"), std::string::npos) << force;
  EXPECT_NE(force.find("gripper.push_force_n"), std::string::npos) << force;
  EXPECT_NE(force.find("900"), std::string::npos) << force;
  EXPECT_NE(force.find("500"), std::string::npos) << force;

  const std::string missing = load_error(data("bad_gripper_missing.yaml"));
  EXPECT_NE(missing.find("gripper.jaw_speed_mps"), std::string::npos) << missing;
}

}  // namespace
}  // namespace rhp::config
