#pragma once
// Real-to-sim: from an observed scene plus priors to the planner's model.
//
// On the robot the planner never sees the world it acts in: it sees observed poses (perception,
// with noise) and knows each object's shape and a prior guess of its mass and friction. This is
// the one path that turns that into a planner root, used by evaluation under perturbed execution
// and by the robot daemon:
//
//   model task   = shapes and priors (mass, friction) of the objects, the target region
//                  (model_task_from_scene; the planner builds its Worlds from it, and keeps them
//                  while the model is unchanged: same_model)
//   root state   = that model's World in the observed state: objects upright and at rest at the
//                  observed planar poses, the tool at its observed pose and jaw, the observed
//                  grasp, no velocities (RootBuilder::root, World::snapshot_of_scene).

#include <vector>

#include "rhp/sim/config.h"
#include "rhp/sim/types.h"

namespace rhp::sim {

/// What the planner assumes about an object it cannot measure.
struct ObjectPrior {
  double mass_kg = 0.1;
  double friction = 0.5;
};

/// The planner's model of an observed scene: one ObjectSpec per observed object (its shape, size
/// and observed pose, the prior's mass and friction), the scene's target region and tool pose.
/// Throws std::invalid_argument if `priors` does not have one entry per object, or if the
/// scene's first object is not the target (the Task convention).
Task model_task_from_scene(const SceneState& scene, const std::vector<ObjectPrior>& priors);

/// True if Worlds built from `a` serve as Worlds of `b`: the same objects (shape, size, height,
/// mass, friction, in order) and the same target region. Poses may differ: a root sets them.
bool same_model(const Task& a, const Task& b);

}  // namespace rhp::sim
