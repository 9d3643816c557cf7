#pragma once
// The cell's DDS messages as C++ values (std-only): what CellBridge publishes and takes. The wire
// types are generated from hal/dds/rhp_cell.idl; conversion.h maps between the two.
//
// Units: metres, radians, nanoseconds on the process's one clock (rhp/lockfree/clock.h) unless a
// name says otherwise.

#include <cstdint>
#include <string>
#include <vector>

#include "rhp/scene/action.h"
#include "rhp/scene/scene.h"

namespace rhp::hal::dds {

/// The observed scene of a cell at `stamp_ns`; `sequence` counts the publisher's scenes.
struct SceneSample {
  std::string cell_id;
  std::int64_t stamp_ns = 0;
  std::uint64_t sequence = 0;
  scene::SceneState scene;
};

/// One decision of the planner: the chosen first action, the best score among the roll-outs
/// that start with it, the roll-outs done, and the scenes predicted after each action of the
/// best roll-out (the horizon).
struct DecisionSample {
  std::string cell_id;
  std::int64_t stamp_ns = 0;
  std::uint64_t sequence = 0;
  std::uint64_t request_id = 0;
  scene::ToolAction action;
  double score = 0.0;
  std::int32_t rollouts = 0;
  std::vector<scene::SceneState> predicted;
};

struct JointTelemetry {
  std::string name;
  double position = 0.0;         ///< rad (rotary joints) or m (lift, gripper)
  double velocity = 0.0;         ///< rad/s or m/s
  double target = 0.0;           ///< commanded position, same unit
  std::uint16_t statusword = 0;  ///< CiA 402 0x6041
  std::string drive_state;       ///< CiA 402 state name
  bool fault = false;
};

/// Statistics of the control loop since it started.
struct LoopTelemetry {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;
  std::uint64_t missed_cycles = 0;
  double period_p50_us = 0.0;
  double period_p99_us = 0.0;
  double period_max_us = 0.0;
  double jitter_max_us = 0.0;
};

struct TelemetrySample {
  std::string cell_id;
  std::int64_t stamp_ns = 0;
  std::uint64_t sequence = 0;
  std::vector<JointTelemetry> joints;
  LoopTelemetry loop;
};

enum class CommandKind : std::uint8_t { kStart, kStop, kPause };
[[nodiscard]] const char* to_string(CommandKind kind) noexcept;

/// An operator's request. (cell_id, issuer, command_id) identifies it; `start` carries the
/// target region (table frame), the other kinds ignore it.
struct CommandSample {
  std::string cell_id;
  std::string issuer;
  std::uint64_t command_id = 0;
  std::int64_t stamp_ns = 0;
  CommandKind kind = CommandKind::kStop;
  double region_x = 0.0;
  double region_y = 0.0;
  double region_radius = 0.0;
};

enum class HealthLevel : std::uint8_t { kOk, kWarn, kError };
[[nodiscard]] const char* to_string(HealthLevel level) noexcept;

/// The state of one component of a cell (e.g. "control-loop", "planner", "drives").
struct HealthSample {
  std::string cell_id;
  std::string component;
  std::int64_t stamp_ns = 0;
  std::uint64_t sequence = 0;
  HealthLevel level = HealthLevel::kOk;
  std::string detail;
};

/// Longest issuer, component, joint or drive-state name; longest health detail (IDL bounds).
inline constexpr std::size_t kMaxNameLength = 63;
inline constexpr std::size_t kMaxTextLength = 255;

}  // namespace rhp::hal::dds
