#pragma once
// Actions and the two action spaces behind one interface.
//
// An Action is the vocabulary's ToolAction (rhp/scene/action.h): a straight-line gripper motion
// expressed in the gripper's frame at the start of the action (dx forward along the jaw's approach
// axis, dy to its left, dyaw counter-clockwise), followed by an optional jaw command. The world
// executes any Action; an ActionSpace says which actions are allowed and maps a policy's raw output
// (a primitive index or a bounded vector) to one.

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "rhp/scene/action.h"
#include "rhp/sim/config.h"

namespace rhp::sim {

using scene::JawCommand;
using Action = scene::ToolAction;
using scene::to_string;

enum class ActionSpaceKind { kDiscrete, kContinuous };
const char* to_string(ActionSpaceKind kind);
/// "discrete" or "continuous"; throws std::invalid_argument otherwise.
ActionSpaceKind parse_action_space_kind(const std::string& text);

/// Raw continuous action vector: (dx, dy, dyaw, jaw); jaw > 0 closes, jaw < 0 opens, and
/// |jaw| < kJawDeadband keeps the jaw as it is.
using ContinuousVector = std::array<double, 4>;
constexpr double kJawDeadband = 1.0 / 3.0;

class ActionSpace {
 public:
  virtual ~ActionSpace() = default;
  [[nodiscard]] virtual ActionSpaceKind kind() const = 0;
  /// Number of primitives (discrete) or 0 (continuous).
  [[nodiscard]] virtual int primitive_count() const = 0;
  /// The primitive's action; throws std::out_of_range for a bad index.
  [[nodiscard]] virtual Action primitive(int index) const = 0;
  [[nodiscard]] virtual std::string primitive_name(int index) const = 0;
  /// Continuous space: the action for a raw vector, each component clipped to its bounds;
  /// `clipped` tells whether any component was out of bounds. Discrete: throws std::logic_error.
  [[nodiscard]] virtual Action from_vector(const ContinuousVector& raw, bool* clipped) const = 0;
  /// Lower/upper bounds of the continuous vector (discrete: the range its primitives span).
  [[nodiscard]] virtual ContinuousVector lower_bound() const = 0;
  [[nodiscard]] virtual ContinuousVector upper_bound() const = 0;
  /// Clips an arbitrary action into this space: continuous clips each component; discrete
  /// replaces it by the nearest primitive. Returns whether it changed the action.
  virtual bool clip(Action& action) const = 0;
};

std::unique_ptr<ActionSpace> make_action_space(ActionSpaceKind kind,
                                               const ActionSpaceConfig& config);

/// Counts actions that were clipped to their space's bounds (for reports).
struct ClipCounter {
  int actions = 0;
  int clipped = 0;
};

}  // namespace rhp::sim
