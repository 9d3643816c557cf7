#include "rhp/hal/dds/conversion.h"

#include <cstring>
#include <stdexcept>

namespace rhp::hal::dds {
namespace {

template <std::size_t N>
void copy_bounded(char (&out)[N], const std::string& in, const char* field) {
  if (in.size() >= N) {
    throw std::invalid_argument(std::string(field) + ": '" + in.substr(0, 32) + "...' is " +
                                std::to_string(in.size()) + " characters, at most " +
                                std::to_string(N - 1) + " allowed");
  }
  std::memcpy(out, in.data(), in.size());
  out[in.size()] = '\0';
}

template <std::size_t N>
std::string read_bounded(const char (&in)[N]) {
  return std::string(in, strnlen(in, N));
}

[[noreturn]] void bad_enum(const char* field, int value) {
  throw std::invalid_argument(std::string(field) + ": value " + std::to_string(value) +
                              " is not one of the IDL's enumerators");
}

rhp_dds_ShapeKind shape_to_wire(scene::ShapeKind kind) {
  return kind == scene::ShapeKind::kCylinder ? rhp_dds_SHAPE_CYLINDER : rhp_dds_SHAPE_BOX;
}
/// The integer a wire enum field holds, read without loading it as the enum type: a peer may
/// send any value, and loading one outside the enumerators is undefined behaviour.
template <class Enum>
std::int32_t wire_enum_value(const Enum& stored) {
  static_assert(sizeof(Enum) == sizeof(std::int32_t), "IDL enums are 32-bit on the wire");
  std::int32_t value = 0;
  std::memcpy(&value, &stored, sizeof value);
  return value;
}

scene::ShapeKind shape_from_wire(const rhp_dds_ShapeKind& stored) {
  const std::int32_t kind = wire_enum_value(stored);
  switch (kind) {
    case rhp_dds_SHAPE_BOX:
      return scene::ShapeKind::kBox;
    case rhp_dds_SHAPE_CYLINDER:
      return scene::ShapeKind::kCylinder;
  }
  bad_enum("objects[].shape", kind);
}

rhp_dds_JawCommand jaw_to_wire(scene::JawCommand jaw) {
  switch (jaw) {
    case scene::JawCommand::kKeep:
      return rhp_dds_JAW_KEEP;
    case scene::JawCommand::kOpen:
      return rhp_dds_JAW_OPEN;
    case scene::JawCommand::kClose:
      return rhp_dds_JAW_CLOSE;
  }
  return rhp_dds_JAW_KEEP;
}
scene::JawCommand jaw_from_wire(const rhp_dds_JawCommand& stored) {
  const std::int32_t jaw = wire_enum_value(stored);
  switch (jaw) {
    case rhp_dds_JAW_KEEP:
      return scene::JawCommand::kKeep;
    case rhp_dds_JAW_OPEN:
      return scene::JawCommand::kOpen;
    case rhp_dds_JAW_CLOSE:
      return scene::JawCommand::kClose;
  }
  bad_enum("action.jaw", jaw);
}

rhp_dds_CommandKind command_to_wire(CommandKind kind) {
  switch (kind) {
    case CommandKind::kStart:
      return rhp_dds_COMMAND_START;
    case CommandKind::kStop:
      return rhp_dds_COMMAND_STOP;
    case CommandKind::kPause:
      return rhp_dds_COMMAND_PAUSE;
  }
  return rhp_dds_COMMAND_STOP;
}
CommandKind command_from_wire(const rhp_dds_CommandKind& stored) {
  const std::int32_t kind = wire_enum_value(stored);
  switch (kind) {
    case rhp_dds_COMMAND_START:
      return CommandKind::kStart;
    case rhp_dds_COMMAND_STOP:
      return CommandKind::kStop;
    case rhp_dds_COMMAND_PAUSE:
      return CommandKind::kPause;
  }
  bad_enum("kind", kind);
}

rhp_dds_HealthLevel health_to_wire(HealthLevel level) {
  switch (level) {
    case HealthLevel::kOk:
      return rhp_dds_HEALTH_OK;
    case HealthLevel::kWarn:
      return rhp_dds_HEALTH_WARN;
    case HealthLevel::kError:
      return rhp_dds_HEALTH_ERROR;
  }
  return rhp_dds_HEALTH_ERROR;
}
HealthLevel health_from_wire(const rhp_dds_HealthLevel& stored) {
  const std::int32_t level = wire_enum_value(stored);
  switch (level) {
    case rhp_dds_HEALTH_OK:
      return HealthLevel::kOk;
    case rhp_dds_HEALTH_WARN:
      return HealthLevel::kWarn;
    case rhp_dds_HEALTH_ERROR:
      return HealthLevel::kError;
  }
  bad_enum("level", level);
}

template <class Element>
auto sequence_of(std::vector<Element>& storage) {
  struct View {
    std::uint32_t length;
    Element* buffer;
  };
  return View{static_cast<std::uint32_t>(storage.size()), storage.data()};
}

}  // namespace

const char* to_string(CommandKind kind) noexcept {
  switch (kind) {
    case CommandKind::kStart:
      return "start";
    case CommandKind::kStop:
      return "stop";
    case CommandKind::kPause:
      return "pause";
  }
  return "?";
}

const char* to_string(HealthLevel level) noexcept {
  switch (level) {
    case HealthLevel::kOk:
      return "ok";
    case HealthLevel::kWarn:
      return "warn";
    case HealthLevel::kError:
      return "error";
  }
  return "?";
}

void scene_to_wire(const scene::SceneState& in, rhp_dds_Scene& out,
                   std::vector<rhp_dds_SceneObject>& object_storage) {
  object_storage.clear();
  object_storage.reserve(in.objects.size());
  for (const scene::SceneObject& object : in.objects) {
    rhp_dds_SceneObject wire{};
    wire.id = object.id;
    wire.shape = shape_to_wire(object.shape);
    wire.size_x = object.size_x;
    wire.size_y = object.size_y;
    wire.height = object.height;
    wire.x = object.x;
    wire.y = object.y;
    wire.z = object.z;
    wire.yaw = object.yaw;
    wire.is_target = object.is_target;
    wire.dropped = object.dropped;
    object_storage.push_back(wire);
  }
  out.table_size_x = in.table_size_x;
  out.table_size_y = in.table_size_y;
  out.region.x = in.region_x;
  out.region.y = in.region_y;
  out.region.radius = in.region_radius;
  const auto objects = sequence_of(object_storage);
  out.objects._maximum = objects.length;
  out.objects._length = objects.length;
  out.objects._buffer = objects.buffer;
  out.objects._release = false;
  out.gripper.x = in.gripper.x;
  out.gripper.y = in.gripper.y;
  out.gripper.yaw = in.gripper.yaw;
  out.gripper.jaw_gap = in.gripper.jaw_gap;
  out.gripper.jaw_closed = in.gripper.jaw_closed;
  out.gripper.grasped = in.gripper.grasped;
  out.finger_length = in.finger_length;
  out.finger_width = in.finger_width;
  out.jaw_open_gap = in.jaw_open_gap;
}

scene::SceneState scene_from_wire(const rhp_dds_Scene& in) {
  scene::SceneState out;
  out.table_size_x = in.table_size_x;
  out.table_size_y = in.table_size_y;
  out.region_x = in.region.x;
  out.region_y = in.region.y;
  out.region_radius = in.region.radius;
  out.objects.reserve(in.objects._length);
  for (std::uint32_t i = 0; i < in.objects._length; ++i) {
    const rhp_dds_SceneObject& wire = in.objects._buffer[i];
    scene::SceneObject object;
    object.id = wire.id;
    object.shape = shape_from_wire(wire.shape);
    object.size_x = wire.size_x;
    object.size_y = wire.size_y;
    object.height = wire.height;
    object.x = wire.x;
    object.y = wire.y;
    object.z = wire.z;
    object.yaw = wire.yaw;
    object.is_target = wire.is_target;
    object.dropped = wire.dropped;
    out.objects.push_back(object);
  }
  out.gripper.x = in.gripper.x;
  out.gripper.y = in.gripper.y;
  out.gripper.yaw = in.gripper.yaw;
  out.gripper.jaw_gap = in.gripper.jaw_gap;
  out.gripper.jaw_closed = in.gripper.jaw_closed;
  out.gripper.grasped = in.gripper.grasped;
  out.finger_length = in.finger_length;
  out.finger_width = in.finger_width;
  out.jaw_open_gap = in.jaw_open_gap;
  return out;
}

void to_wire(const SceneSample& in, WireScene& out) {
  out.sample = rhp_dds_SceneState{};
  copy_bounded(out.sample.cell_id, in.cell_id, "cell_id");
  out.sample.stamp_ns = in.stamp_ns;
  out.sample.sequence_number = in.sequence;
  scene_to_wire(in.scene, out.sample.scene, out.objects);
}

SceneSample from_wire(const rhp_dds_SceneState& in) {
  SceneSample out;
  out.cell_id = read_bounded(in.cell_id);
  out.stamp_ns = in.stamp_ns;
  out.sequence = in.sequence_number;
  out.scene = scene_from_wire(in.scene);
  return out;
}

void to_wire(const DecisionSample& in, WireDecision& out) {
  out.sample = rhp_dds_PlannerDecision{};
  copy_bounded(out.sample.cell_id, in.cell_id, "cell_id");
  out.sample.stamp_ns = in.stamp_ns;
  out.sample.sequence_number = in.sequence;
  out.sample.request_id = in.request_id;
  out.sample.action.dx = in.action.dx;
  out.sample.action.dy = in.action.dy;
  out.sample.action.dyaw = in.action.dyaw;
  out.sample.action.jaw = jaw_to_wire(in.action.jaw);
  out.sample.score = in.score;
  out.sample.rollouts = in.rollouts;
  out.predicted.assign(in.predicted.size(), rhp_dds_Scene{});
  out.predicted_objects.resize(in.predicted.size());
  for (std::size_t i = 0; i < in.predicted.size(); ++i) {
    scene_to_wire(in.predicted[i], out.predicted[i], out.predicted_objects[i]);
  }
  const auto predicted = sequence_of(out.predicted);
  out.sample.predicted._maximum = predicted.length;
  out.sample.predicted._length = predicted.length;
  out.sample.predicted._buffer = predicted.buffer;
  out.sample.predicted._release = false;
}

DecisionSample from_wire(const rhp_dds_PlannerDecision& in) {
  DecisionSample out;
  out.cell_id = read_bounded(in.cell_id);
  out.stamp_ns = in.stamp_ns;
  out.sequence = in.sequence_number;
  out.request_id = in.request_id;
  out.action.dx = in.action.dx;
  out.action.dy = in.action.dy;
  out.action.dyaw = in.action.dyaw;
  out.action.jaw = jaw_from_wire(in.action.jaw);
  out.score = in.score;
  out.rollouts = in.rollouts;
  out.predicted.reserve(in.predicted._length);
  for (std::uint32_t i = 0; i < in.predicted._length; ++i) {
    out.predicted.push_back(scene_from_wire(in.predicted._buffer[i]));
  }
  return out;
}

void to_wire(const TelemetrySample& in, WireTelemetry& out) {
  out.sample = rhp_dds_ArmTelemetry{};
  copy_bounded(out.sample.cell_id, in.cell_id, "cell_id");
  out.sample.stamp_ns = in.stamp_ns;
  out.sample.sequence_number = in.sequence;
  out.joints.assign(in.joints.size(), rhp_dds_JointState{});
  for (std::size_t i = 0; i < in.joints.size(); ++i) {
    const JointTelemetry& joint = in.joints[i];
    rhp_dds_JointState& wire = out.joints[i];
    copy_bounded(wire.name, joint.name, "joints[].name");
    wire.position = joint.position;
    wire.velocity = joint.velocity;
    wire.target = joint.target;
    wire.statusword = joint.statusword;
    copy_bounded(wire.drive_state, joint.drive_state, "joints[].drive_state");
    wire.fault = joint.fault;
  }
  const auto joints = sequence_of(out.joints);
  out.sample.joints._maximum = joints.length;
  out.sample.joints._length = joints.length;
  out.sample.joints._buffer = joints.buffer;
  out.sample.joints._release = false;
  out.sample.loop.cycles = in.loop.cycles;
  out.sample.loop.overruns = in.loop.overruns;
  out.sample.loop.missed_cycles = in.loop.missed_cycles;
  out.sample.loop.period_p50_us = in.loop.period_p50_us;
  out.sample.loop.period_p99_us = in.loop.period_p99_us;
  out.sample.loop.period_max_us = in.loop.period_max_us;
  out.sample.loop.jitter_max_us = in.loop.jitter_max_us;
}

TelemetrySample from_wire(const rhp_dds_ArmTelemetry& in) {
  TelemetrySample out;
  out.cell_id = read_bounded(in.cell_id);
  out.stamp_ns = in.stamp_ns;
  out.sequence = in.sequence_number;
  out.joints.reserve(in.joints._length);
  for (std::uint32_t i = 0; i < in.joints._length; ++i) {
    const rhp_dds_JointState& wire = in.joints._buffer[i];
    JointTelemetry joint;
    joint.name = read_bounded(wire.name);
    joint.position = wire.position;
    joint.velocity = wire.velocity;
    joint.target = wire.target;
    joint.statusword = wire.statusword;
    joint.drive_state = read_bounded(wire.drive_state);
    joint.fault = wire.fault;
    out.joints.push_back(joint);
  }
  out.loop.cycles = in.loop.cycles;
  out.loop.overruns = in.loop.overruns;
  out.loop.missed_cycles = in.loop.missed_cycles;
  out.loop.period_p50_us = in.loop.period_p50_us;
  out.loop.period_p99_us = in.loop.period_p99_us;
  out.loop.period_max_us = in.loop.period_max_us;
  out.loop.jitter_max_us = in.loop.jitter_max_us;
  return out;
}

void to_wire(const CommandSample& in, WireCommand& out) {
  out.sample = rhp_dds_Command{};
  copy_bounded(out.sample.cell_id, in.cell_id, "cell_id");
  copy_bounded(out.sample.issuer, in.issuer, "issuer");
  out.sample.command_id = in.command_id;
  out.sample.stamp_ns = in.stamp_ns;
  out.sample.kind = command_to_wire(in.kind);
  out.sample.target_region.x = in.region_x;
  out.sample.target_region.y = in.region_y;
  out.sample.target_region.radius = in.region_radius;
}

CommandSample from_wire(const rhp_dds_Command& in) {
  CommandSample out;
  out.cell_id = read_bounded(in.cell_id);
  out.issuer = read_bounded(in.issuer);
  out.command_id = in.command_id;
  out.stamp_ns = in.stamp_ns;
  out.kind = command_from_wire(in.kind);
  out.region_x = in.target_region.x;
  out.region_y = in.target_region.y;
  out.region_radius = in.target_region.radius;
  return out;
}

void to_wire(const HealthSample& in, WireHealth& out) {
  out.sample = rhp_dds_Health{};
  copy_bounded(out.sample.cell_id, in.cell_id, "cell_id");
  copy_bounded(out.sample.component, in.component, "component");
  out.sample.stamp_ns = in.stamp_ns;
  out.sample.sequence_number = in.sequence;
  out.sample.level = health_to_wire(in.level);
  copy_bounded(out.sample.detail, in.detail, "detail");
}

HealthSample from_wire(const rhp_dds_Health& in) {
  HealthSample out;
  out.cell_id = read_bounded(in.cell_id);
  out.component = read_bounded(in.component);
  out.stamp_ns = in.stamp_ns;
  out.sequence = in.sequence_number;
  out.level = health_from_wire(in.level);
  out.detail = read_bounded(in.detail);
  return out;
}

}  // namespace rhp::hal::dds
