#pragma once
// The value types of the table task under their rhp::sim names. The scene vocabulary (observed
// scene, shapes, actions, jaw, frames, judgement) lives in the light library rhp::scene
// (sim/scene/); the task instances in rhp/sim/task.h. This header includes both and re-exports
// the vocabulary's names into rhp::sim, so code written against rhp::sim keeps compiling.

#include "rhp/scene/action.h"
#include "rhp/scene/frames.h"
#include "rhp/scene/judgement.h"
#include "rhp/scene/scene.h"
#include "rhp/sim/task.h"

namespace rhp::sim {

using scene::GripperState;
using scene::JawCommand;
using scene::Outcome;
using scene::PlanarPose;
using scene::SceneObject;
using scene::SceneState;
using scene::ShapeKind;
using scene::to_string;

}  // namespace rhp::sim
