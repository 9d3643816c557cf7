#include "rhp/scene/frames.h"

#include <cmath>

namespace rhp::scene {

PlanarPose compose(const PlanarPose& frame, const PlanarPose& local) noexcept {
  const double c = std::cos(frame.yaw);
  const double s = std::sin(frame.yaw);
  return {frame.x + c * local.x - s * local.y, frame.y + s * local.x + c * local.y,
          frame.yaw + local.yaw};
}

PlanarPose relative(const PlanarPose& frame, const PlanarPose& global) noexcept {
  const double c = std::cos(frame.yaw);
  const double s = std::sin(frame.yaw);
  const double dx = global.x - frame.x;
  const double dy = global.y - frame.y;
  return {c * dx + s * dy, -s * dx + c * dy, global.yaw - frame.yaw};
}

double wrap_angle(double angle) noexcept {
  constexpr double kPi = 3.14159265358979323846;
  double a = std::fmod(angle + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

}  // namespace rhp::scene
