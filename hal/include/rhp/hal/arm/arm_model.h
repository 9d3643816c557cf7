#pragma once
// The SCARA-type arm that does the planar table work: five drives
//   shoulder (rad), elbow (rad), wrist yaw (rad)  — revolute, vertical axes
//   lift (m)                                       — prismatic, sets the working height
//   gripper (m)                                    — parallel-jaw opening width
//
// Frames (rhp/scene/frames.h). Poses here are in the cell frame: x, y in the plane of the table
// surface, yaw about +z; the table lies in it at the cell's table placement (identity in the
// shipped cell). The arm base sits at (base_x, base_y) with its zero direction at base_yaw. With
// joint angles q1 (shoulder), q2 (elbow), q3 (wrist), in the base frame:
//   x = l1 cos q1 + l2 cos(q1 + q2),  y = l1 sin q1 + l2 sin(q1 + q2),  yaw = q1 + q2 + q3.
// Inverse kinematics is closed form; the elbow branch (sign of q2) is a configuration choice and
// never changes during a motion.
//
// Contract: every function here is pure, allocation-free and noexcept, so it may run in the
// control cycle; failures come back as IkStatus values, not exceptions.

#include <array>
#include <cstddef>
#include <cstdint>

#include "rhp/scene/frames.h"

namespace rhp::hal::arm {

enum class Joint : std::uint8_t { kShoulder = 0, kElbow = 1, kWrist = 2, kLift = 3, kGripper = 4 };
inline constexpr std::size_t kJointCount = 5;
inline constexpr std::array<const char*, kJointCount> kJointNames{"shoulder", "elbow", "wrist",
                                                                  "lift", "gripper"};
[[nodiscard]] constexpr std::size_t index(Joint j) noexcept {
  return static_cast<std::size_t>(j);
}

/// Joint positions (rad, rad, rad, m, m) in Joint order; also used for velocities/accelerations.
using JointVector = std::array<double, kJointCount>;

/// Tool-centre pose in the plane of the cell frame (rhp/scene/frames.h states the frames).
using scene::PlanarPose;

struct JointLimits {
  double min = 0.0;      ///< rad or m
  double max = 0.0;      ///< rad or m
  double max_vel = 0.0;  ///< rad/s or m/s, > 0
  double max_acc = 0.0;  ///< rad/s^2 or m/s^2, > 0
};

/// Joint position <-> drive position (CiA 402 0x607A/0x6064, int32 counts):
/// counts = offset_counts + position * counts_per_unit. A negative counts_per_unit flips the sense.
struct EncoderScale {
  double counts_per_unit = 1.0;  ///< counts per rad or per m, non-zero
  double offset_counts = 0.0;    ///< counts at joint position 0
};

enum class ElbowBranch : std::uint8_t { kPositive, kNegative };

struct ArmGeometry {
  double link1 = 0.0;  ///< shoulder axis to elbow axis, m
  double link2 = 0.0;  ///< elbow axis to wrist axis (tool centre), m
  double base_x = 0.0;
  double base_y = 0.0;
  double base_yaw = 0.0;
  ElbowBranch elbow = ElbowBranch::kPositive;
  /// Allowed distance of the tool centre from the shoulder axis, m. Staying off the full-extension
  /// and folded singularities keeps joint velocities finite for straight-line moves.
  double reach_min = 0.0;
  double reach_max = 0.0;
  /// Cell-frame rectangle the tool centre may visit, m.
  double workspace_x_min = 0.0;
  double workspace_x_max = 0.0;
  double workspace_y_min = 0.0;
  double workspace_y_max = 0.0;
};

enum class IkStatus : std::uint8_t {
  kOk,
  kOutsideWorkspace,  ///< outside the cell-frame rectangle
  kOutsideReach,      ///< outside [reach_min, reach_max] (includes geometrically unreachable)
  kJointLimit,        ///< a solution exists but violates a joint position limit
  kNotFinite,         ///< NaN or infinite input
};
[[nodiscard]] const char* to_string(IkStatus status) noexcept;

struct IkResult {
  IkStatus status = IkStatus::kOk;
  /// Joint that violated its limit (kJointLimit only).
  Joint joint = Joint::kShoulder;
  /// Shoulder, elbow and wrist filled in; lift and gripper are copied from the reference.
  JointVector q{};
};

class ArmModel {
 public:
  ArmModel() = default;
  ArmModel(const ArmGeometry& geometry, const std::array<JointLimits, kJointCount>& limits,
           const std::array<EncoderScale, kJointCount>& encoders) noexcept
      : geometry_(geometry), limits_(limits), encoders_(encoders) {}

  [[nodiscard]] const ArmGeometry& geometry() const noexcept { return geometry_; }
  [[nodiscard]] const JointLimits& limits(Joint j) const noexcept { return limits_[index(j)]; }
  [[nodiscard]] const std::array<JointLimits, kJointCount>& limits() const noexcept {
    return limits_;
  }
  [[nodiscard]] const EncoderScale& encoder(Joint j) const noexcept { return encoders_[index(j)]; }

  /// Tool-centre pose in the cell frame.
  [[nodiscard]] PlanarPose forward(const JointVector& q) const noexcept;

  /// Closed-form IK on the configured elbow branch. Among the 2*pi-equivalent shoulder and wrist
  /// angles it picks the one nearest `reference` (the current joint position) that lies within
  /// limits, so consecutive solutions along a path are continuous.
  [[nodiscard]] IkResult inverse(const PlanarPose& pose,
                                 const JointVector& reference) const noexcept;

  /// Workspace and reach check of a cell-frame pose (no joint limits).
  [[nodiscard]] IkStatus check_workspace(const PlanarPose& pose) const noexcept;

  /// True when every joint is within its position limits; `violating` names the first that is not.
  [[nodiscard]] bool within_limits(const JointVector& q, Joint* violating = nullptr) const noexcept;

  /// Joint position to drive counts, rounded. False when the result does not fit in an int32.
  [[nodiscard]] bool to_counts(Joint j, double position, std::int32_t& counts) const noexcept;
  [[nodiscard]] double from_counts(Joint j, std::int32_t counts) const noexcept;

 private:
  ArmGeometry geometry_;
  std::array<JointLimits, kJointCount> limits_{};
  std::array<EncoderScale, kJointCount> encoders_{};
};

/// Angle wrapped to (-pi, pi].
using scene::wrap_angle;

}  // namespace rhp::hal::arm
