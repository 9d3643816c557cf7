#include "rhp/hal/dds/cell_bridge.h"

#include <cmath>
#include <sstream>

namespace rhp::hal::dds {
namespace {

std::string format(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

std::string validate_command(const CommandSample& command, const std::string& cell_id,
                             const CommandLimits& limits) {
  if (command.cell_id != cell_id) {
    return "cell_id '" + command.cell_id + "' is not this cell ('" + cell_id + "')";
  }
  if (command.issuer.empty()) return "issuer is empty (a command must say who sent it)";
  if (command.command_id == 0) return "command_id is 0 (ids start at 1)";
  if (command.kind != CommandKind::kStart) return {};
  if (!std::isfinite(command.region_x) || !std::isfinite(command.region_y) ||
      std::abs(command.region_x) > limits.centre_limit_m ||
      std::abs(command.region_y) > limits.centre_limit_m) {
    return "start: target region centre (" + format(command.region_x) + ", " +
           format(command.region_y) + ") m is outside [-" + format(limits.centre_limit_m) + ", " +
           format(limits.centre_limit_m) + "] m on x and y";
  }
  if (!std::isfinite(command.region_radius) || command.region_radius < limits.min_radius_m ||
      command.region_radius > limits.max_radius_m) {
    return "start: target region radius " + format(command.region_radius) + " m is outside [" +
           format(limits.min_radius_m) + ", " + format(limits.max_radius_m) + "] m";
  }
  return {};
}

CellBridge::CellBridge(const DdsSettings& settings, const CommandLimits& limits)
    : settings_(settings),
      limits_(limits),
      participant_(settings_),
      scenes_(participant_),
      decisions_(participant_),
      telemetry_(participant_),
      health_(participant_),
      commands_(participant_) {}

template <class Sample>
DdsResult CellBridge::published(Publication<Sample>& publication, std::int64_t stamp_ns,
                                DdsResult result) {
  if (result.ok() && observer_)
    observer_(WireTraits<Sample>::kTopic, stamp_ns,
              to_cdr(WireTraits<Sample>::kTopic, publication.last_wire()));
  return result;
}

DdsResult CellBridge::publish_scene(std::int64_t stamp_ns, const scene::SceneState& scene) {
  scene_scratch_.cell_id = settings_.cell_id;
  scene_scratch_.stamp_ns = stamp_ns;
  scene_scratch_.sequence = ++scene_sequence_;
  scene_scratch_.scene = scene;
  return published(scenes_, stamp_ns, scenes_.publish(scene_scratch_));
}

DdsResult CellBridge::publish_decision(DecisionSample decision) {
  decision.cell_id = settings_.cell_id;
  decision.sequence = ++decision_sequence_;
  const std::int64_t stamp_ns = decision.stamp_ns;
  return published(decisions_, stamp_ns, decisions_.publish(decision));
}

DdsResult CellBridge::publish_telemetry(TelemetrySample telemetry) {
  telemetry.cell_id = settings_.cell_id;
  telemetry.sequence = ++telemetry_sequence_;
  const std::int64_t stamp_ns = telemetry.stamp_ns;
  return published(telemetry_, stamp_ns, telemetry_.publish(telemetry));
}

DdsResult CellBridge::publish_health(HealthSample health) {
  health.cell_id = settings_.cell_id;
  health.sequence = ++health_sequence_;
  const std::int64_t stamp_ns = health.stamp_ns;
  return published(health_, stamp_ns, health_.publish(health));
}

std::uint32_t CellBridge::matched_readers(TopicKind kind) const {
  switch (kind) {
    case TopicKind::kScene:
      return scenes_.writer().matched_readers();
    case TopicKind::kDecision:
      return decisions_.writer().matched_readers();
    case TopicKind::kTelemetry:
      return telemetry_.writer().matched_readers();
    case TopicKind::kHealth:
      return health_.writer().matched_readers();
    case TopicKind::kCommand:
      return 0;
  }
  return 0;
}

std::vector<ReceivedCommand> CellBridge::take_commands() {
  std::vector<ReceivedCommand> received;
  Taken<CommandSample> taken = commands_.take();
  for (CommandSample& command : taken.samples) {
    ReceivedCommand entry;
    entry.rejection = validate_command(command, settings_.cell_id, limits_);
    entry.accepted = entry.rejection.empty();
    entry.command = std::move(command);
    received.push_back(std::move(entry));
  }
  for (const std::string& reason : taken.malformed) {
    ReceivedCommand entry;
    entry.rejection = "malformed command sample: " + reason;
    received.push_back(std::move(entry));
  }
  if (!taken.status.ok()) {
    ReceivedCommand entry;
    entry.rejection = taken.status.message;
    received.push_back(std::move(entry));
  }
  return received;
}

}  // namespace rhp::hal::dds
