#include "rhp/heuristic/scripted.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace rhp::heuristic {
namespace {

using sim::ContinuousVector;
using sim::SceneObject;
using sim::SceneState;

double wrap(double a) {
  return std::remainder(a, 2.0 * M_PI);
}

/// Half of an object's extent along the gripper's closing axis.
double half_width_across(const SceneObject& o, double gripper_yaw) {
  if (o.shape == sim::ShapeKind::kCylinder) return o.size_x / 2.0;
  const double rel = o.yaw - gripper_yaw;
  return std::abs(o.size_x / 2.0 * std::sin(rel)) + std::abs(o.size_y / 2.0 * std::cos(rel));
}

double footprint_radius(const SceneObject& o) {
  return o.shape == sim::ShapeKind::kCylinder ? o.size_x / 2.0
                                              : std::hypot(o.size_x, o.size_y) / 2.0;
}

void to_gripper_frame(const SceneState& s, double wx, double wy, double& lx, double& ly) {
  const double c = std::cos(s.gripper.yaw);
  const double sn = std::sin(s.gripper.yaw);
  lx = c * wx + sn * wy;
  ly = -sn * wx + c * wy;
}

bool between_fingers(const SceneState& s, const SceneObject& o) {
  double lx = 0.0;
  double ly = 0.0;
  to_gripper_frame(s, o.x - s.gripper.x, o.y - s.gripper.y, lx, ly);
  return std::abs(lx) <= s.finger_length / 2.0 + 0.008 &&
         std::abs(ly) + half_width_across(o, s.gripper.yaw) <= s.gripper.jaw_gap / 2.0;
}

double gaussian_log_density(double x, double mean, double sigma) {
  const double z = (x - mean) / sigma;
  return -0.5 * z * z - std::log(sigma) - 0.5 * std::log(2.0 * M_PI);
}

}  // namespace

namespace {

/// The narrowest width of an object's footprint (m).
double narrowest_width(const SceneObject& o) {
  return o.shape == sim::ShapeKind::kCylinder ? o.size_x : std::min(o.size_x, o.size_y);
}

/// Distance from point p to the segment a-b.
double distance_to_segment(double px, double py, double ax, double ay, double bx, double by) {
  const double dx = bx - ax;
  const double dy = by - ay;
  const double len2 = dx * dx + dy * dy;
  const double t =
      len2 > 0.0 ? std::clamp(((px - ax) * dx + (py - ay) * dy) / len2, 0.0, 1.0) : 0.0;
  return std::hypot(px - (ax + t * dx), py - (ay + t * dy));
}

/// A point the open jaw can stand at without overlapping another object (except `ignore`).
double clearance_at(const SceneState& s, double x, double y, int ignore) {
  const double jaw_radius = s.jaw_open_gap / 2.0 + s.finger_width;
  double clearance = std::numeric_limits<double>::infinity();
  for (int i = 0; i < static_cast<int>(s.objects.size()); ++i) {
    if (i == ignore || s.objects[static_cast<std::size_t>(i)].dropped) continue;
    const SceneObject& o = s.objects[static_cast<std::size_t>(i)];
    clearance =
        std::min(clearance, std::hypot(o.x - x, o.y - y) - footprint_radius(o) - jaw_radius);
  }
  return clearance;
}

/// The first object (not `ignore`, not dropped) whose footprint comes within `keep_off` (plus
/// its own radius) of the segment a->b, nearest to a; -1 if none. An object nearest to the
/// segment at b itself does not count: b is meant to be next to it, the way does not pass it.
int first_obstruction(const SceneState& s, double ax, double ay, double bx, double by,
                      double keep_off, int ignore) {
  int best = -1;
  double best_distance = std::numeric_limits<double>::infinity();
  const double dx = bx - ax;
  const double dy = by - ay;
  const double len2 = dx * dx + dy * dy;
  if (len2 <= 0.0) return -1;
  for (int i = 0; i < static_cast<int>(s.objects.size()); ++i) {
    const SceneObject& o = s.objects[static_cast<std::size_t>(i)];
    if (i == ignore || o.dropped) continue;
    const double reach = footprint_radius(o) + keep_off;
    if (((o.x - ax) * dx + (o.y - ay) * dy) / len2 >= 1.0) continue;
    if (distance_to_segment(o.x, o.y, ax, ay, bx, by) >= reach) continue;
    const double d = std::hypot(o.x - ax, o.y - ay);
    if (d < best_distance) {
      best_distance = d;
      best = i;
    }
  }
  return best;
}

/// Smallest gap between a disc of `radius` at (x, y) and every object but `ignore` (footprint
/// discs), and the table edges.
double disc_clearance(const SceneState& s, double x, double y, double radius, int ignore) {
  double gap =
      std::min(s.table_size_x / 2.0 - std::abs(x), s.table_size_y / 2.0 - std::abs(y)) - radius;
  for (int i = 0; i < static_cast<int>(s.objects.size()); ++i) {
    const SceneObject& o = s.objects[static_cast<std::size_t>(i)];
    if (i == ignore || o.dropped) continue;
    gap = std::min(gap, std::hypot(o.x - x, o.y - y) - footprint_radius(o) - radius);
  }
  return gap;
}

}  // namespace

ContinuousVector scripted_nominal_action(const SceneState& s, const sim::ActionSpace& space,
                                         const ScriptedConfig& config) {
  const SceneObject& target = s.target();
  const sim::GripperState& g = s.gripper;
  const ContinuousVector hi = space.upper_bound();
  const double max_step = std::max(hi[0], 1e-6);
  auto move_world = [&](double wx, double wy, double dyaw, double jaw) {
    const double norm = std::hypot(wx, wy);
    if (norm > max_step) {
      wx *= max_step / norm;
      wy *= max_step / norm;
    }
    double lx = 0.0;
    double ly = 0.0;
    to_gripper_frame(s, wx, wy, lx, ly);
    return ContinuousVector{lx, ly, std::clamp(wrap(dyaw), -hi[2], hi[2]), jaw};
  };
  // Go to a pose (x, y, yaw), passing around the target rather than sweep it, and around clutter
  // on the way rather than shove it (shoved clutter ends up anywhere, also over an edge).
  const double target_radius = footprint_radius(target);
  const double jaw_radius = s.jaw_open_gap / 2.0 + s.finger_width;
  // Circle around object o (centre ox, oy, footprint radius r) towards the bearing of the goal:
  // at least keep_off from its footprint, at most 1 rad of the way per action.
  auto circle_around = [&](double ox, double oy, double r, double keep_off, double x, double y,
                           double yaw) {
    const double gripper_angle = std::atan2(g.y - oy, g.x - ox);
    const double turn = wrap(std::atan2(y - oy, x - ox) - gripper_angle);
    const double radius = std::max(r + keep_off + 0.01, std::hypot(g.x - ox, g.y - oy));
    const double angle = gripper_angle + std::clamp(turn, -1.0, 1.0);
    return move_world(ox + radius * std::cos(angle) - g.x, oy + radius * std::sin(angle) - g.y,
                      yaw - g.yaw, 0.0);
  };
  auto go_to = [&](double x, double y, double yaw) {
    const double keep_off = target_radius + jaw_radius + 0.01;
    const double gripper_angle = std::atan2(g.y - target.y, g.x - target.x);
    const double goal_angle = std::atan2(y - target.y, x - target.x);
    const double turn = wrap(goal_angle - gripper_angle);
    if (distance_to_segment(target.x, target.y, g.x, g.y, x, y) < keep_off && std::abs(turn) > 0.5)
      return circle_around(target.x, target.y, target_radius, jaw_radius + 0.01, x, y, yaw);
    const int in_the_way =
        first_obstruction(s, g.x, g.y, x, y, jaw_radius + 0.005, sim::Task::kTargetIndex);
    if (in_the_way >= 0) {
      const SceneObject& o = s.objects[static_cast<std::size_t>(in_the_way)];
      return circle_around(o.x, o.y, footprint_radius(o), jaw_radius + 0.005, x, y, yaw);
    }
    return move_world(x - g.x, y - g.y, yaw - g.yaw, 0.0);
  };

  // Heading tolerance: a discrete space turns in fixed steps, so it cannot line up closer than
  // half its smallest turn.
  // Likewise its translations: lateral line-up within a bit more than half its shortest step.
  double yaw_tolerance = 0.0;
  double lateral_step_tolerance = 0.0;
  if (space.kind() == sim::ActionSpaceKind::kDiscrete) {
    double smallest_turn = std::numeric_limits<double>::infinity();
    double shortest_step = std::numeric_limits<double>::infinity();
    for (int i = 0; i < space.primitive_count(); ++i) {
      const sim::Action p = space.primitive(i);
      if (p.dyaw != 0.0) smallest_turn = std::min(smallest_turn, std::abs(p.dyaw));
      const double step = std::hypot(p.dx, p.dy);
      if (step > 0.0) shortest_step = std::min(shortest_step, step);
    }
    if (std::isfinite(smallest_turn)) yaw_tolerance = 0.55 * smallest_turn;
    if (std::isfinite(shortest_step)) lateral_step_tolerance = 0.55 * shortest_step;
  }

  // Where the target goes next: the region centre, or, when clutter lies on the straight way
  // there, a via point beside the first such object, on the side with more room.
  double goal_x = s.region_x;
  double goal_y = s.region_y;
  {
    const int blocker = first_obstruction(s, target.x, target.y, s.region_x, s.region_y,
                                          target_radius + 0.005, sim::Task::kTargetIndex);
    if (blocker >= 0) {
      const SceneObject& o = s.objects[static_cast<std::size_t>(blocker)];
      const double dx = s.region_x - target.x;
      const double dy = s.region_y - target.y;
      const double len = std::max(std::hypot(dx, dy), 1e-9);
      const double nx = -dy / len;  // left of the way
      const double ny = dx / len;
      const double side_of_blocker = (o.x - target.x) * nx + (o.y - target.y) * ny;
      const double offset = footprint_radius(o) + target_radius + 0.02;
      double best_room = -std::numeric_limits<double>::infinity();
      for (double side : {1.0, -1.0}) {
        // Pass on the side away from the blocker's offset; the other side only if that is worse.
        const double vx = o.x + side * nx * offset;
        const double vy = o.y + side * ny * offset;
        double room = disc_clearance(s, vx, vy, target_radius, sim::Task::kTargetIndex);
        if (side * side_of_blocker > 0.0) room -= 0.01;
        if (room > best_room) {
          best_room = room;
          goal_x = vx;
          goal_y = vy;
        }
      }
      if (best_room < 0.0) {  // no room beside it: straight on, the blocker gets shoved
        goal_x = s.region_x;
        goal_y = s.region_y;
      }
    }
  }

  // Carrying the target: bring it to the goal.
  if (g.grasped == sim::Task::kTargetIndex)
    return move_world(goal_x - target.x, goal_y - target.y, 0.0, 0.0);
  // Holding something else, or closed on nothing: open.
  if (g.jaw_closed) return {0.0, 0.0, 0.0, -1.0};

  const double to_goal_x = goal_x - target.x;
  const double to_goal_y = goal_y - target.y;
  const double to_goal = std::max(std::hypot(to_goal_x, to_goal_y), 1e-9);
  const double ux = to_goal_x / to_goal;
  const double uy = to_goal_y / to_goal;

  if (narrowest_width(target) > s.jaw_open_gap - config.grasp_margin) {
    // Too wide for the jaw: push it. Line up behind it on the goal's line, facing it
    // with the jaw open (both fingers on its face), then push towards the goal.
    const double push_yaw = std::atan2(uy, ux);
    const double standoff = target_radius + s.finger_length / 2.0 + config.approach_gap;
    const double bx = target.x - ux * standoff;
    const double by = target.y - uy * standoff;
    double lx = 0.0;
    double ly = 0.0;
    to_gripper_frame(s, bx - g.x, by - g.y, lx, ly);
    const bool lined_up = std::abs(ly) < std::max(0.02, lateral_step_tolerance) && lx < 0.03 &&
                          lx > -0.08 &&
                          std::abs(wrap(push_yaw - g.yaw)) < std::max(0.15, yaw_tolerance);
    if (!lined_up) return go_to(bx, by, push_yaw);
    // Push so that the target's centre reaches the goal (the fingers touch its back).
    const double contact_gap = std::max(0.0, lx) + config.approach_gap;
    return move_world(ux * (to_goal + contact_gap), uy * (to_goal + contact_gap), push_yaw - g.yaw,
                      0.0);
  }

  // Graspable. Target between the open fingers: grasp.
  if (between_fingers(s, target)) return {0.0, 0.0, 0.0, 1.0};
  // Choose the approach: the jaw must close across the target's narrow side (a box whose other
  // side is too wide), and from the side whose pre-grasp point is free and nearest.
  // A cylinder fits any way: candidates around the gripper's bearing to it (straight on first), so
  // that the choice stays put while the gripper closes in. A box: its four sides, less those too
  // wide for the jaw.
  const double bearing = std::atan2(target.y - g.y, target.x - g.x);
  std::vector<double> approach_yaws;
  const bool wide_x =
      target.shape == sim::ShapeKind::kBox && target.size_x > s.jaw_open_gap - config.grasp_margin;
  const bool wide_y =
      target.shape == sim::ShapeKind::kBox && target.size_y > s.jaw_open_gap - config.grasp_margin;
  for (int k = 0; k < 8; ++k) {
    if (target.shape == sim::ShapeKind::kCylinder) {
      approach_yaws.push_back(bearing + k * M_PI / 4.0);
      continue;
    }
    if (k % 2 == 1) continue;
    // The jaw closes along the gripper's y axis: approaching along the box's x axis (even k/2)
    // closes across its y side.
    const bool along_x = (k / 2) % 2 == 0;
    if (along_x && wide_y) continue;
    if (!along_x && wide_x) continue;
    approach_yaws.push_back(target.yaw + k * M_PI / 4.0);
  }
  const double standoff = target_radius + s.finger_length / 2.0 + config.pregrasp_gap;
  // Cost of an approach: how far it turns away from the gripper's bearing to the target and from
  // its current heading (both stable while the gripper closes in, so the choice sticks), the width
  // the jaw closes across (narrow sides leave slack for noise), and whether its pre-grasp point is
  // blocked or off the table.
  double best_cost = std::numeric_limits<double>::infinity();
  double best_yaw = bearing;
  for (double yaw : approach_yaws) {
    const double px = target.x - std::cos(yaw) * standoff;
    const double py = target.y - std::sin(yaw) * standoff;
    const double closing_width = target.shape == sim::ShapeKind::kCylinder ? target.size_x
                                 : std::abs(std::remainder(yaw - target.yaw, M_PI)) < 0.1
                                     ? target.size_y
                                     : target.size_x;
    double cost = 0.5 * std::abs(wrap(yaw - bearing)) + 0.5 * std::abs(wrap(yaw - g.yaw)) +
                  8.0 * closing_width;
    if (clearance_at(s, px, py, sim::Task::kTargetIndex) < 0.0) cost += 2.0;
    if (std::abs(px) > s.table_size_x / 2.0 || std::abs(py) > s.table_size_y / 2.0) cost += 1.5;
    if (cost < best_cost) {
      best_cost = cost;
      best_yaw = yaw;
    }
  }
  const double ax = std::cos(best_yaw);
  const double ay = std::sin(best_yaw);
  const double px = target.x - ax * standoff;
  const double py = target.y - ay * standoff;
  double lx = 0.0;
  double ly = 0.0;
  to_gripper_frame(s, px - g.x, py - g.y, lx, ly);
  // Lined up when the target will end between the fingers with room to spare: the closing
  // fingers centre it (the grasp is physical), so the lateral tolerance is the jaw's slack.
  const double closing_width = target.shape == sim::ShapeKind::kCylinder ? target.size_x
                               : std::abs(std::remainder(best_yaw - target.yaw, M_PI)) < 0.1
                                   ? target.size_y
                                   : target.size_x;
  const double lateral_tolerance =
      std::max({0.008, (s.jaw_open_gap - closing_width) / 2.0 - config.grasp_slack_margin,
                lateral_step_tolerance});
  const bool lined_up = std::abs(ly) < lateral_tolerance && lx < 0.03 && lx > -0.1 &&
                        std::abs(wrap(best_yaw - g.yaw)) < std::max(0.2, yaw_tolerance);
  if (!lined_up) return go_to(px, py, best_yaw);
  // Advance onto the target so that it ends between the fingers.
  return move_world(target.x - g.x, target.y - g.y, best_yaw - g.yaw, 0.0);
}

std::array<double, 4> scripted_noise_sigma(const ContinuousVector& nominal,
                                           const ScriptedConfig& config) {
  const double translation = config.translation_noise +
                             config.translation_noise_share * std::hypot(nominal[0], nominal[1]);
  const double rotation =
      config.rotation_noise + config.rotation_noise_share * std::abs(nominal[2]);
  return {translation, translation, rotation, config.jaw_noise};
}

ScriptedHeuristic::ScriptedHeuristic(const sim::SimConfig& sim, const ScriptedConfig& config)
    : sim_(sim), config_(config) {}

std::unique_ptr<sim::Heuristic> ScriptedHeuristic::clone() const {
  return std::make_unique<ScriptedHeuristic>(sim_, config_);
}

sim::PolicySample ScriptedHeuristic::sample(const SceneState& state, const sim::ActionSpace& space,
                                            sim::Rng& rng) const {
  const ContinuousVector nominal = scripted_nominal_action(state, space, config_);
  sim::PolicySample out;
  if (space.kind() == sim::ActionSpaceKind::kContinuous) {
    const std::array<double, 4> sigma = scripted_noise_sigma(nominal, config_);
    for (std::size_t i = 0; i < 4; ++i) {
      out.raw[i] = nominal[i] + sigma[i] * rng.normal();
      out.log_prob += gaussian_log_density(out.raw[i], nominal[i], sigma[i]);
    }
    out.action = space.from_vector(out.raw, nullptr);
    return out;
  }
  // Discrete: softmax over the negative distance of each primitive to the nominal action, in
  // units of the shortest step, with rotation measured in translation units (one turn primitive
  // weighs as one shortest step).
  const ContinuousVector hi = space.upper_bound();
  double unit = hi[0];
  for (int i = 0; i < space.primitive_count(); ++i) {
    const sim::Action p = space.primitive(i);
    const double step = std::hypot(p.dx, p.dy);
    if (step > 0.0) unit = std::min(unit, step);
  }
  const double rot_scale = unit / std::max(hi[2], 1e-9);
  const sim::JawCommand nominal_jaw = nominal[3] >= sim::kJawDeadband    ? sim::JawCommand::kClose
                                      : nominal[3] <= -sim::kJawDeadband ? sim::JawCommand::kOpen
                                                                         : sim::JawCommand::kKeep;
  // Clip the nominal move to one primitive's reach so that "far" does not favour nothing.
  double nx = nominal[0];
  double ny = nominal[1];
  double nr = nominal[2] * rot_scale;
  const double reach = std::hypot(nx, ny, nr);
  if (reach > hi[0]) {
    nx *= hi[0] / reach;
    ny *= hi[0] / reach;
    nr *= hi[0] / reach;
  }
  const int n = space.primitive_count();
  std::vector<double> logits(static_cast<std::size_t>(n));
  double max_logit = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const sim::Action p = space.primitive(i);
    double d = std::hypot(p.dx - nx, p.dy - ny, p.dyaw * rot_scale - nr) / unit;
    if (p.jaw != nominal_jaw) d += 1.5;
    logits[static_cast<std::size_t>(i)] = -d / config_.discrete_temperature;
    max_logit = std::max(max_logit, logits[static_cast<std::size_t>(i)]);
  }
  double total = 0.0;
  for (double& l : logits) total += std::exp(l - max_logit);
  const double log_norm = max_logit + std::log(total);
  double u = rng.uniform();
  int chosen = n - 1;
  for (int i = 0; i < n; ++i) {
    u -= std::exp(logits[static_cast<std::size_t>(i)] - log_norm);
    if (u < 0.0) {
      chosen = i;
      break;
    }
  }
  out.primitive = chosen;
  out.action = space.primitive(chosen);
  out.log_prob = logits[static_cast<std::size_t>(chosen)] - log_norm;
  return out;
}

double ScriptedHeuristic::value(const SceneState& s) const {
  const sim::RewardConfig& r = sim_.reward;
  for (const SceneObject& o : s.objects)
    if (o.dropped) return r.drop;
  const SceneObject& target = s.target();
  const double to_region = std::hypot(target.x - s.region_x, target.y - s.region_y);
  if (to_region <= s.region_radius) return r.success;
  double remaining = to_region / config_.expected_progress + 1.0;
  if (s.gripper.grasped != sim::Task::kTargetIndex) {
    remaining +=
        std::hypot(target.x - s.gripper.x, target.y - s.gripper.y) / config_.expected_progress +
        1.0;
  }
  const double discount_n = std::pow(r.discount, remaining);
  double v =
      discount_n * r.success +
      r.per_action * (r.discount < 1.0 ? (1.0 - discount_n) / (1.0 - r.discount) : remaining);
  for (const SceneObject& o : s.objects) {
    const double edge =
        std::min(s.table_size_x / 2.0 - std::abs(o.x), s.table_size_y / 2.0 - std::abs(o.y)) -
        footprint_radius(o);
    if (edge < config_.edge_danger)
      v += 0.5 * r.drop * (1.0 - std::max(edge, 0.0) / config_.edge_danger);
  }
  return v;
}

void ScriptedHeuristic::evaluate(const std::vector<const SceneState*>& states,
                                 const sim::ActionSpace& space, const std::vector<sim::Rng*>& rngs,
                                 std::vector<sim::HeuristicOutput>& out) {
  out.resize(states.size());
  for (std::size_t i = 0; i < states.size(); ++i) {
    out[i].sample = sample(*states[i], space, *rngs[i]);
    out[i].value = value(*states[i]);
  }
}

}  // namespace rhp::heuristic
