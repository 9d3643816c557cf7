#include "rhp/hal/arm/arm_model.h"

#include <cmath>
#include <limits>

namespace rhp::hal::arm {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;

// The 2*pi-equivalent of `angle` within [min, max] closest to `reference`; NaN when none is.
double nearest_equivalent(double angle, double reference, double min, double max) noexcept {
  const double base = angle + kTwoPi * std::round((reference - angle) / kTwoPi);
  double best = std::numeric_limits<double>::quiet_NaN();
  double best_distance = std::numeric_limits<double>::infinity();
  for (int k = -2; k <= 2; ++k) {
    const double candidate = base + kTwoPi * k;
    if (candidate < min || candidate > max) {
      continue;
    }
    const double distance = std::fabs(candidate - reference);
    if (distance < best_distance) {
      best_distance = distance;
      best = candidate;
    }
  }
  return best;
}

}  // namespace

const char* to_string(IkStatus status) noexcept {
  switch (status) {
    case IkStatus::kOk:
      return "ok";
    case IkStatus::kOutsideWorkspace:
      return "outside the workspace rectangle";
    case IkStatus::kOutsideReach:
      return "outside the arm's reach";
    case IkStatus::kJointLimit:
      return "joint position limit";
    case IkStatus::kNotFinite:
      return "not a finite pose";
  }
  return "?";
}

PlanarPose ArmModel::forward(const JointVector& q) const noexcept {
  const ArmGeometry& g = geometry_;
  const double q1 = q[index(Joint::kShoulder)];
  const double q12 = q1 + q[index(Joint::kElbow)];
  const double bx = g.link1 * std::cos(q1) + g.link2 * std::cos(q12);
  const double by = g.link1 * std::sin(q1) + g.link2 * std::sin(q12);
  const double c = std::cos(g.base_yaw);
  const double s = std::sin(g.base_yaw);
  PlanarPose pose;
  pose.x = g.base_x + c * bx - s * by;
  pose.y = g.base_y + s * bx + c * by;
  pose.yaw = wrap_angle(g.base_yaw + q12 + q[index(Joint::kWrist)]);
  return pose;
}

IkStatus ArmModel::check_workspace(const PlanarPose& pose) const noexcept {
  const ArmGeometry& g = geometry_;
  if (!std::isfinite(pose.x) || !std::isfinite(pose.y) || !std::isfinite(pose.yaw)) {
    return IkStatus::kNotFinite;
  }
  if (pose.x < g.workspace_x_min || pose.x > g.workspace_x_max || pose.y < g.workspace_y_min ||
      pose.y > g.workspace_y_max) {
    return IkStatus::kOutsideWorkspace;
  }
  const double r = std::hypot(pose.x - g.base_x, pose.y - g.base_y);
  if (r < g.reach_min || r > g.reach_max || r > g.link1 + g.link2 ||
      r < std::fabs(g.link1 - g.link2)) {
    return IkStatus::kOutsideReach;
  }
  return IkStatus::kOk;
}

IkResult ArmModel::inverse(const PlanarPose& pose, const JointVector& reference) const noexcept {
  IkResult result;
  result.q = reference;
  result.status = check_workspace(pose);
  if (result.status != IkStatus::kOk) {
    return result;
  }
  const ArmGeometry& g = geometry_;
  const double dx = pose.x - g.base_x;
  const double dy = pose.y - g.base_y;
  const double c = std::cos(g.base_yaw);
  const double s = std::sin(g.base_yaw);
  const double bx = c * dx + s * dy;
  const double by = -s * dx + c * dy;
  const double r2 = bx * bx + by * by;
  double c2 = (r2 - g.link1 * g.link1 - g.link2 * g.link2) / (2.0 * g.link1 * g.link2);
  c2 = std::fmax(-1.0, std::fmin(1.0, c2));  // reach was checked; clamp rounding only
  double q2 = std::acos(c2);
  if (g.elbow == ElbowBranch::kNegative) {
    q2 = -q2;
  }
  const double q1_raw =
      std::atan2(by, bx) - std::atan2(g.link2 * std::sin(q2), g.link1 + g.link2 * std::cos(q2));

  const JointLimits& l1 = limits_[index(Joint::kShoulder)];
  const JointLimits& l2 = limits_[index(Joint::kElbow)];
  const JointLimits& l3 = limits_[index(Joint::kWrist)];
  const double q1 = nearest_equivalent(q1_raw, reference[index(Joint::kShoulder)], l1.min, l1.max);
  if (std::isnan(q1)) {
    result.status = IkStatus::kJointLimit;
    result.joint = Joint::kShoulder;
    return result;
  }
  if (q2 < l2.min || q2 > l2.max) {
    result.status = IkStatus::kJointLimit;
    result.joint = Joint::kElbow;
    return result;
  }
  const double q3_raw = pose.yaw - g.base_yaw - q1 - q2;
  const double q3 = nearest_equivalent(q3_raw, reference[index(Joint::kWrist)], l3.min, l3.max);
  if (std::isnan(q3)) {
    result.status = IkStatus::kJointLimit;
    result.joint = Joint::kWrist;
    return result;
  }
  result.q[index(Joint::kShoulder)] = q1;
  result.q[index(Joint::kElbow)] = q2;
  result.q[index(Joint::kWrist)] = q3;
  return result;
}

bool ArmModel::within_limits(const JointVector& q, Joint* violating) const noexcept {
  for (std::size_t i = 0; i < kJointCount; ++i) {
    if (!(q[i] >= limits_[i].min && q[i] <= limits_[i].max)) {
      if (violating != nullptr) {
        *violating = static_cast<Joint>(i);
      }
      return false;
    }
  }
  return true;
}

bool ArmModel::to_counts(Joint j, double position, std::int32_t& counts) const noexcept {
  const EncoderScale& e = encoders_[index(j)];
  const double value = std::round(e.offset_counts + position * e.counts_per_unit);
  if (!(value >= static_cast<double>(std::numeric_limits<std::int32_t>::min()) &&
        value <= static_cast<double>(std::numeric_limits<std::int32_t>::max()))) {
    return false;
  }
  counts = static_cast<std::int32_t>(value);
  return true;
}

double ArmModel::from_counts(Joint j, std::int32_t counts) const noexcept {
  const EncoderScale& e = encoders_[index(j)];
  return (static_cast<double>(counts) - e.offset_counts) / e.counts_per_unit;
}

}  // namespace rhp::hal::arm
