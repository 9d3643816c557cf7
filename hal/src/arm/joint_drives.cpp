#include "rhp/hal/arm/joint_drives.h"

#include <stdexcept>
#include <string>

namespace rhp::hal::arm {

std::array<std::size_t, kJointCount> drive_of_each_joint(
    const std::vector<canopen::DriveConfig>& drives) {
  std::array<std::size_t, kJointCount> map{};
  for (std::size_t j = 0; j < kJointCount; ++j) {
    bool found = false;
    for (std::size_t d = 0; d < drives.size(); ++d) {
      if (drives[d].name == kJointNames[j]) {
        map[j] = d;
        found = true;
      }
    }
    if (!found) {
      throw std::invalid_argument(std::string("drives: no drive named '") + kJointNames[j] +
                                  "' (the arm needs shoulder, elbow, wrist, lift, gripper)");
    }
  }
  return map;
}

}  // namespace rhp::hal::arm
