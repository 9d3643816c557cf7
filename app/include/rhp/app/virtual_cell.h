#pragma once
// The virtual cell's scene service: the requests a scene source sends to `rhp virtual-cell`
// over its scene socket (line JSON, app/control_socket.h), answered from its CellWorld.
//
//   {"command": "prepare", "index": K[, "region": {"x", "y"[, "radius"]}]}
//        task K of the cell's stream; reply {"ok", "task": <Task JSON>}: the cell's catalogue of
//        the objects (shapes, prior masses and frictions), the region, the tool's start pose
//        (table frame). The table is cleared until lay-out.
//   {"command": "lay-out"}   places the prepared task's objects; refused (ok false, why) while
//                            the tool is away from the start pose
//   {"command": "clear"}     takes every object off the table
//   {"command": "scene"}     {"ok", "scene": <scene JSON>, "time_s"}: an observation (poses
//                            with noise, no masses); {"ok": false} while the table is clear
//   {"command": "truth"}     {"ok", "scene", "at_rest"}: the executed world exactly (for tests
//                            and reports, which say so)
//   {"command": "status"}    {"ok", "laid_out", "steps", "late_periods", "dropped_periods"}

#include <nlohmann/json.hpp>

#include "rhp/app/cell_world.h"

namespace rhp::app {

/// Answers one scene-service request from `world` (never throws for a bad request: the reply
/// says what is wrong).
[[nodiscard]] nlohmann::json handle_virtual_cell_request(CellWorld& world,
                                                         const nlohmann::json& request);

/// The options of a CellWorld for the cell file at `path` (arm kinematics and encoders, the
/// gripper, the table placement, the simulation's defaults with the cell's gripper).
[[nodiscard]] CellWorldOptions cell_world_options(const std::string& cell_path,
                                                  std::uint64_t task_seed);

}  // namespace rhp::app
