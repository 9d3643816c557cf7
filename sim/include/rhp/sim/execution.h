#pragma once
// Perturbed execution: the executed world is not the planner's model (ExecutionConfig).
//
//  - perturb_task: the executed task's masses and frictions, each object's drawn independently as
//    nominal x U(1 - spread, 1 + spread). Shapes and poses are unchanged.
//  - observe_scene: what the agent sees of the executed world: object poses with Gaussian noise
//    (planar position and yaw); the tool's own pose, jaw and grasp come from the arm's encoders and
//    the gripper, exactly. Drop flags are kept (an object that left the table is seen to be gone).
// Both draw only from the Rng they are given, so an episode's perturbation is reproducible from
// its seed.

#include "rhp/sim/config.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/types.h"

namespace rhp::sim {

Task perturb_task(const Task& nominal, const ExecutionConfig& config, Rng& rng);
void observe_scene(const SceneState& truth, const ExecutionConfig& config, Rng& rng,
                   SceneState& observed);

}  // namespace rhp::sim
