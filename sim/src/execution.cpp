#include "rhp/sim/execution.h"

#include <cmath>

namespace rhp::sim {

Task perturb_task(const Task& nominal, const ExecutionConfig& config, Rng& rng) {
  Task executed = nominal;
  for (ObjectSpec& o : executed.objects) {
    o.mass_kg *= rng.uniform(1.0 - config.mass_spread, 1.0 + config.mass_spread);
    o.friction *= rng.uniform(1.0 - config.friction_spread, 1.0 + config.friction_spread);
  }
  return executed;
}

void observe_scene(const SceneState& truth, const ExecutionConfig& config, Rng& rng,
                   SceneState& observed) {
  observed = truth;
  for (SceneObject& o : observed.objects) {
    o.x += config.position_noise_m * rng.normal();
    o.y += config.position_noise_m * rng.normal();
    o.yaw = std::remainder(o.yaw + config.yaw_noise_rad * rng.normal(), 2.0 * M_PI);
  }
}

}  // namespace rhp::sim
