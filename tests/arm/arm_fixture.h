#pragma once
// Loads the good arm fixture once per test (tests/arm/data/arm_good.yaml).
#include <string>

#include "rhp/hal/arm/arm_config.h"

namespace rhp::hal::arm::testing {

inline std::string data_path(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}
inline ArmConfig good_config() {
  return load_arm_config(data_path("arm_good.yaml"));
}

}  // namespace rhp::hal::arm::testing
