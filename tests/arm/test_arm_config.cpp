// The `arm:` section: the good fixture parses to the documented values, every bad fixture is
// refused with its key path and value, and the shipped config/cell.yaml is valid.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "arm_fixture.h"
#include "rhp/hal/arm/arm_config.h"

namespace rhp::hal::arm {
namespace {

using testing::data_path;

TEST(ArmConfig, GoodFixtureParses) {
  const ArmConfig cfg = testing::good_config();
  EXPECT_DOUBLE_EQ(cfg.model.geometry().link1, 0.55);
  EXPECT_DOUBLE_EQ(cfg.model.geometry().link2, 0.50);
  EXPECT_EQ(cfg.model.geometry().elbow, ElbowBranch::kPositive);
  EXPECT_DOUBLE_EQ(cfg.model.geometry().workspace_x_min, -0.38);
  EXPECT_DOUBLE_EQ(cfg.model.limits(Joint::kWrist).max_vel, 6.0);
  EXPECT_DOUBLE_EQ(cfg.model.encoder(Joint::kLift).counts_per_unit, 13107200.0);
  EXPECT_DOUBLE_EQ(cfg.motion.cartesian.max_speed, 0.15);
  EXPECT_DOUBLE_EQ(cfg.motion.jaw_open, 0.08);
  EXPECT_DOUBLE_EQ(cfg.motion.home[index(Joint::kElbow)], 2.67);
  EXPECT_DOUBLE_EQ(cfg.control.rate_hz, 250.0);
  EXPECT_DOUBLE_EQ(cfg.control.bus_load_limit, 0.6);
}

TEST(ArmConfig, ShippedCellYamlIsValid) {
  const ArmConfig cfg = load_arm_config(config::default_config_dir() + "/cell.yaml");
  EXPECT_GT(cfg.control.rate_hz, 0.0);
}

struct BadCase {
  const char* file;
  const char* expected;  // substring of the error message
};

class BadArmConfig : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadArmConfig, IsRefusedNamingKeyAndValue) {
  const BadCase& c = GetParam();
  try {
    (void)load_arm_config(data_path(c.file));
    FAIL() << c.file << " was accepted";
  } catch (const config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(c.expected), std::string::npos) << "message: " << what;
    EXPECT_NE(what.find(c.file), std::string::npos) << "message names the file: " << what;
  }
}

INSTANTIATE_TEST_SUITE_P(Fixtures, BadArmConfig,
                         ::testing::Values(BadCase{"bad_joint_min_max.yaml",
                                                   "arm.joints.shoulder.max"},
                                           BadCase{"bad_unknown_key.yaml", "max_time_scal"},
                                           BadCase{"bad_reach.yaml", "arm.kinematics.reach_min_m"},
                                           BadCase{"bad_home.yaml", "home joints put the tool"},
                                           BadCase{"bad_rate.yaml", "arm.control.rate_hz"},
                                           BadCase{"bad_counts.yaml", "outside int32"},
                                           BadCase{"bad_missing_joint.yaml", "grippr"}),
                         [](const ::testing::TestParamInfo<BadCase>& param_info) {
                           std::string name = param_info.param.file;
                           return name.substr(0, name.find('.'));
                         });

}  // namespace
}  // namespace rhp::hal::arm

// The shipped cell's `arm:` scaling must fit the drive emulation of `drives: sim:` (raw counts):
// otherwise the virtual arm would clamp or fault on moves the arm layer considers legal.
#include "rhp/hal/canopen/cell_config.h"

namespace rhp::hal::arm {
namespace {

TEST(ArmConfig, ShippedCellArmLimitsFitTheDriveEmulation) {
  const std::string cell = config::default_config_dir() + "/cell.yaml";
  const ArmConfig arm = load_arm_config(cell);
  const canopen::CanCellConfig can = canopen::load_can_config(cell);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const canopen::DriveConfig* drive = nullptr;
    for (const auto& d : can.drives) {
      if (d.name == kJointNames[j]) {
        drive = &d;
      }
    }
    ASSERT_NE(drive, nullptr) << "no drive named " << kJointNames[j];
    const JointLimits& l = arm.model.limits(static_cast<Joint>(j));
    const EncoderScale& e = arm.model.encoder(static_cast<Joint>(j));
    std::int32_t lo = 0;
    std::int32_t hi = 0;
    ASSERT_TRUE(arm.model.to_counts(static_cast<Joint>(j), l.min, lo));
    ASSERT_TRUE(arm.model.to_counts(static_cast<Joint>(j), l.max, hi));
    EXPECT_GE(std::min(lo, hi), drive->sim.min_counts) << kJointNames[j];
    EXPECT_LE(std::max(lo, hi), drive->sim.max_counts) << kJointNames[j];
    EXPECT_LE(l.max_vel * std::fabs(e.counts_per_unit), drive->sim.max_velocity_cps)
        << kJointNames[j];
    EXPECT_LE(l.max_acc * std::fabs(e.counts_per_unit), drive->sim.max_accel_cps2)
        << kJointNames[j];
  }
}

}  // namespace
}  // namespace rhp::hal::arm
