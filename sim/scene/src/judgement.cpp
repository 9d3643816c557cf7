#include "rhp/scene/judgement.h"

#include <cmath>

namespace rhp::scene {

const char* to_string(Outcome outcome) {
  switch (outcome) {
    case Outcome::kRunning:
      return "running";
    case Outcome::kSuccess:
      return "success";
    case Outcome::kDropped:
      return "dropped";
    case Outcome::kTimeout:
      return "timeout";
  }
  return "unknown";
}

bool outside_table(double x, double y, double size_x, double size_y) noexcept {
  return std::abs(x) > size_x / 2.0 || std::abs(y) > size_y / 2.0;
}

bool below_rest(double z, double rest_z, double drop_depth) noexcept {
  return z < rest_z - drop_depth;
}

bool in_region(double x, double y, double region_x, double region_y, double radius) noexcept {
  return std::hypot(x - region_x, y - region_y) <= radius;
}

bool object_dropped(const SceneState& scene, int index, double drop_depth) noexcept {
  if (index < 0 || index >= static_cast<int>(scene.objects.size())) return false;
  const SceneObject& o = scene.objects[static_cast<std::size_t>(index)];
  return o.dropped || outside_table(o.x, o.y, scene.table_size_x, scene.table_size_y) ||
         below_rest(o.z, o.height / 2.0, drop_depth);
}

Outcome judge_scene(const SceneState& scene, int actions_taken,
                    const JudgementRules& rules) noexcept {
  if (scene.objects.empty()) return Outcome::kRunning;
  for (int i = 0; i < static_cast<int>(scene.objects.size()); ++i)
    if (object_dropped(scene, i, rules.drop_depth)) return Outcome::kDropped;
  const SceneObject& t = scene.target();
  if (in_region(t.x, t.y, scene.region_x, scene.region_y, scene.region_radius))
    return Outcome::kSuccess;
  if (actions_taken >= rules.max_actions) return Outcome::kTimeout;
  return Outcome::kRunning;
}

}  // namespace rhp::scene
