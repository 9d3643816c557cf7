#pragma once
// A hand-built task shared by the demonstrator tests.

#include <cmath>

#include "rhp/sim/task.h"

namespace rhp::heuristic::test_tasks {

/// A lone graspable box 25 cm from the region, the open jaw 10 cm behind it facing it.
inline sim::Task lone_target_task() {
  sim::Task task;
  task.seed = 0;
  task.index = 0;
  sim::ObjectSpec target;
  target.size_x = target.size_y = 0.04;
  target.height = 0.05;
  target.mass_kg = 0.1;
  target.x = 0.1;
  target.y = 0.0;
  task.objects.push_back(target);
  task.region_x = -0.15;
  task.region_y = 0.0;
  task.region_radius = 0.05;
  task.gripper_x = 0.2;
  task.gripper_y = 0.0;
  task.gripper_yaw = M_PI;
  return task;
}

}  // namespace rhp::heuristic::test_tasks
