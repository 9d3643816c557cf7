#pragma once
// The observed scene (rhp/scene/scene.h) as JSON: what a scene source sends (the virtual cell's
// scene socket; later the scene topic and the session recording). Lossless: numbers are written
// with round-trip precision, so a scene read back equals the scene written.
//
//   {"table": {"x": m, "y": m}, "region": {"x": m, "y": m, "radius": m},
//    "objects": [{"id": int, "shape": "box"|"cylinder", "size_x": m, "size_y": m, "height": m,
//                 "x": m, "y": m, "z": m, "yaw": rad, "target": bool, "dropped": bool}, ...],
//    "gripper": {"x": m, "y": m, "yaw": rad, "jaw_gap": m, "jaw_closed": bool, "grasped": int},
//    "finger": {"length": m, "width": m}, "jaw_open_gap": m}
//
// Reading checks every field (missing, wrong type, not finite, sizes not > 0, a grasp index
// outside the objects) and throws std::invalid_argument naming it.

#include <nlohmann/json_fwd.hpp>

#include "rhp/scene/scene.h"

namespace rhp::scene {

void to_json(nlohmann::json& j, const SceneState& scene);
void from_json(const nlohmann::json& j, SceneState& scene);

}  // namespace rhp::scene
