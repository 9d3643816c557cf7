#include "rhp/heuristic/scripted.h"

#include <algorithm>
#include <cmath>
#include <limits>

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

  // Carrying the target: bring it to the region centre.
  if (g.grasped == sim::Task::kTargetIndex)
    return move_world(s.region_x - target.x, s.region_y - target.y, 0.0, 0.0);
  // Holding something else, or closed on nothing: open.
  if (g.jaw_closed) return {0.0, 0.0, 0.0, -1.0};
  // Target between the open fingers: grasp.
  if (between_fingers(s, target)) return {0.0, 0.0, 0.0, 1.0};

  // Approach the target from the gripper's side, jaw open, facing it; advance onto it once
  // lined up so that it ends between the fingers.
  const double to_target_x = target.x - g.x;
  const double to_target_y = target.y - g.y;
  const double to_target = std::max(std::hypot(to_target_x, to_target_y), 1e-9);
  const double ux = to_target_x / to_target;
  const double uy = to_target_y / to_target;
  const double approach_yaw = std::atan2(uy, ux);
  const double yaw_error = wrap(approach_yaw - g.yaw);
  const double standoff = footprint_radius(target) + config.approach_gap;
  if (to_target > standoff + 0.01) {
    // Close in to the stand-off point while turning to face the target.
    return move_world(to_target_x - ux * standoff, to_target_y - uy * standoff, yaw_error, 0.0);
  }
  if (std::abs(yaw_error) > 0.15) return {0.0, 0.0, std::clamp(yaw_error, -hi[2], hi[2]), 0.0};
  return move_world(to_target_x, to_target_y, yaw_error, 0.0);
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
    const std::array<double, 4> sigma = {config_.translation_noise, config_.translation_noise,
                                         config_.rotation_noise, config_.jaw_noise};
    for (std::size_t i = 0; i < 4; ++i) {
      out.raw[i] = nominal[i] + sigma[i] * rng.normal();
      out.log_prob += gaussian_log_density(out.raw[i], nominal[i], sigma[i]);
    }
    out.action = space.from_vector(out.raw, nullptr);
    return out;
  }
  // Discrete: softmax over the negative distance of each primitive to the nominal action, with
  // rotation measured in translation units (one turn primitive weighs as one step primitive).
  const ContinuousVector hi = space.upper_bound();
  const double rot_scale = hi[0] / std::max(hi[2], 1e-9);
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
    double d = std::hypot(p.dx - nx, p.dy - ny, p.dyaw * rot_scale - nr) / hi[0];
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
