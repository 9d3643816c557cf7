#pragma once
// The task's success and drop rules (README "The task"), stated once: the simulation judges its
// worlds with these predicates and the executive judges an observed scene with judge_scene().
//
//  - Dropped: an object whose centre leaves the table top's rectangle (|x| > size_x / 2 or
//    |y| > size_y / 2, table frame), or whose centre lies more than `drop_depth` below its rest
//    height (it fell over the edge or off its base), or that the observer already reported as
//    dropped. A drop fails the episode, even with the target in the region (checked first).
//  - Success: the target's centre within the region's radius (distance <= radius) and the
//    target not dropped.
//  - Timeout: `max_actions` actions taken without success or drop.

#include "rhp/scene/scene.h"

namespace rhp::scene {

enum class Outcome { kRunning, kSuccess, kDropped, kTimeout };
[[nodiscard]] const char* to_string(Outcome outcome);

struct JudgementRules {
  double drop_depth = 0.02;  ///< m below the rest height
  int max_actions = 35;
};

/// Centre (x, y) outside the table top of size (size_x, size_y) centred at the origin.
[[nodiscard]] bool outside_table(double x, double y, double size_x, double size_y) noexcept;
/// Centre height z more than drop_depth below the rest height.
[[nodiscard]] bool below_rest(double z, double rest_z, double drop_depth) noexcept;
/// Point (x, y) inside the disc of `radius` about (region_x, region_y).
[[nodiscard]] bool in_region(double x, double y, double region_x, double region_y,
                             double radius) noexcept;

/// Object `index` of `scene` dropped (rest height: upright, height / 2). False for a bad index.
[[nodiscard]] bool object_dropped(const SceneState& scene, int index, double drop_depth) noexcept;
/// Outcome of an observed scene after `actions_taken` actions. A scene without objects is
/// kRunning (nothing to judge: the caller's observation is incomplete).
[[nodiscard]] Outcome judge_scene(const SceneState& scene, int actions_taken,
                                  const JudgementRules& rules) noexcept;

}  // namespace rhp::scene
