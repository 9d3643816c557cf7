#pragma once
// Which drive of the cell (`drives:`, matched by name) moves which joint of the arm.

#include <array>
#include <cstddef>
#include <vector>

#include "rhp/hal/arm/arm_model.h"
#include "rhp/hal/canopen/cell_config.h"

namespace rhp::hal::arm {

/// Index into `drives` of each joint's drive, in Joint order. Throws std::invalid_argument
/// naming the first joint without a drive of its name.
[[nodiscard]] std::array<std::size_t, kJointCount> drive_of_each_joint(
    const std::vector<canopen::DriveConfig>& drives);

}  // namespace rhp::hal::arm
