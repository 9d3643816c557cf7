#include "rhp/sim/real_to_sim.h"

#include <stdexcept>
#include <string>

namespace rhp::sim {

Task model_task_from_scene(const SceneState& scene, const std::vector<ObjectPrior>& priors) {
  if (priors.size() != scene.objects.size())
    throw std::invalid_argument("model_task_from_scene: " + std::to_string(priors.size()) +
                                " priors for " + std::to_string(scene.objects.size()) +
                                " observed objects");
  if (scene.objects.empty() || !scene.objects[Task::kTargetIndex].is_target)
    throw std::invalid_argument(
        "model_task_from_scene: the scene's first object must be the target");
  Task task;
  task.region_x = scene.region_x;
  task.region_y = scene.region_y;
  task.region_radius = scene.region_radius;
  task.gripper_x = scene.gripper.x;
  task.gripper_y = scene.gripper.y;
  task.gripper_yaw = scene.gripper.yaw;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    ObjectSpec spec;
    spec.shape = o.shape;
    spec.size_x = o.size_x;
    spec.size_y = o.size_y;
    spec.height = o.height;
    spec.mass_kg = priors[i].mass_kg;
    spec.friction = priors[i].friction;
    spec.x = o.x;
    spec.y = o.y;
    spec.yaw = o.yaw;
    task.objects.push_back(spec);
  }
  return task;
}

bool same_model(const Task& a, const Task& b) {
  if (a.objects.size() != b.objects.size()) return false;
  if (a.region_x != b.region_x || a.region_y != b.region_y || a.region_radius != b.region_radius)
    return false;
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    const ObjectSpec& p = a.objects[i];
    const ObjectSpec& q = b.objects[i];
    if (p.shape != q.shape || p.size_x != q.size_x || p.size_y != q.size_y ||
        p.height != q.height || p.mass_kg != q.mass_kg || p.friction != q.friction)
      return false;
  }
  return true;
}

}  // namespace rhp::sim
