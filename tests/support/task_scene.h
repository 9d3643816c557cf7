#pragma once
// Test and benchmark support: the scene a task starts in, built without a World (no ODE), for code
// that only reads scenes (images, features, heuristics).

#include <cstddef>

#include "rhp/sim/task_generator.h"
#include "rhp/sim/types.h"

namespace rhp::test_support {

/// Objects at their task poses, the region, and the gripper at its start pose with the jaw open.
inline sim::SceneState scene_of_task(const sim::Task& task) {
  sim::SceneState s;
  s.region_x = task.region_x;
  s.region_y = task.region_y;
  s.region_radius = task.region_radius;
  for (std::size_t k = 0; k < task.objects.size(); ++k) {
    const sim::ObjectSpec& o = task.objects[k];
    sim::SceneObject so;
    so.shape = o.shape;
    so.size_x = o.size_x;
    so.size_y = o.size_y;
    so.height = o.height;
    so.x = o.x;
    so.y = o.y;
    so.yaw = o.yaw;
    so.is_target = k == static_cast<std::size_t>(sim::Task::kTargetIndex);
    s.objects.push_back(so);
  }
  s.gripper.x = task.gripper_x;
  s.gripper.y = task.gripper_y;
  s.gripper.yaw = task.gripper_yaw;
  s.gripper.jaw_gap = s.jaw_open_gap;
  return s;
}

}  // namespace rhp::test_support
