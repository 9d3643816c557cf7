#include "rhp/app/virtual_cell.h"

#include <chrono>

#include "rhp/hal/arm/arm_config.h"
#include "rhp/rt/executive_config.h"
#include "rhp/sim/scene_json.h"

namespace rhp::app {

CellWorldOptions cell_world_options(const std::string& cell_path, std::uint64_t task_seed) {
  CellWorldOptions o;
  sim::apply_cell_gripper(o.sim, cell_path);
  const hal::arm::ArmConfig arm = hal::arm::load_arm_config(cell_path);
  o.arm = arm.model;
  o.jaw_open_m = arm.motion.jaw_open;
  o.jaw_closed_m = arm.motion.jaw_closed;
  o.table = rt::load_executive_settings(cell_path).table;
  o.task_seed = task_seed;
  return o;
}

nlohmann::json handle_virtual_cell_request(CellWorld& world, const nlohmann::json& request) {
  auto refuse = [](const std::string& why) {
    return nlohmann::json{{"ok", false}, {"error", why}};
  };
  if (!request.contains("command") || !request["command"].is_string())
    return refuse("a request needs \"command\": prepare, lay-out, clear, scene, truth, status");
  const std::string command = request["command"].get<std::string>();
  try {
    if (command == "prepare") {
      if (!request.contains("index") || !request["index"].is_number_integer() ||
          request["index"].get<long long>() < 0 || request["index"].get<long long>() > 1'000'000)
        return refuse("prepare: \"index\" must be an integer in [0, 1000000]");
      std::optional<double> rx, ry, rr;
      if (request.contains("region")) {
        const nlohmann::json& r = request["region"];
        if (!r.is_object() || !r.contains("x") || !r.contains("y") || !r["x"].is_number() ||
            !r["y"].is_number() || (r.contains("radius") && !r["radius"].is_number()))
          return refuse("prepare: \"region\" must be {\"x\": m, \"y\": m[, \"radius\": m]}");
        rx = r["x"].get<double>();
        ry = r["y"].get<double>();
        if (r.contains("radius")) rr = r["radius"].get<double>();
      }
      const sim::Task task = world.prepare(request["index"].get<int>(), rx, ry, rr);
      return {{"ok", true}, {"task", task}};
    }
    if (command == "lay-out") {
      world.lay_out();
      return {{"ok", true}};
    }
    if (command == "clear") {
      world.clear();
      return {{"ok", true}};
    }
    if (command == "scene") {
      scene::SceneState scene;
      if (!world.observe(scene)) return refuse("scene: the table is clear");
      const double time_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
              .count();
      return {{"ok", true}, {"scene", scene}, {"time_s", time_s}};
    }
    if (command == "truth") {
      scene::SceneState scene;
      bool at_rest = false;
      if (!world.truth(scene, &at_rest)) return refuse("truth: the table is clear");
      return {{"ok", true}, {"scene", scene}, {"at_rest", at_rest}};
    }
    if (command == "status") {
      scene::SceneState scene;
      const CellWorldStats s = world.stats();
      return {{"ok", true},
              {"laid_out", world.truth(scene)},
              {"steps", s.steps},
              {"late_periods", s.late_periods},
              {"dropped_periods", s.dropped_periods}};
    }
  } catch (const std::exception& e) {
    return refuse(e.what());
  }
  return refuse("unknown command '" + command +
                "' (prepare, lay-out, clear, scene, truth, status)");
}

}  // namespace rhp::app
