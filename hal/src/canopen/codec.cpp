#include "rhp/hal/canopen/codec.h"

namespace rhp::hal::canopen {
namespace {

CanFrame frame_of(std::uint32_t id, std::uint8_t len) {
  CanFrame f;
  f.id = id;
  f.len = len;
  return f;
}

bool valid_node(std::uint8_t node) {
  return node >= 1 && node <= 127;
}

CanFrame sdo_frame(std::uint32_t cob, std::uint8_t cmd, std::uint16_t index, std::uint8_t sub,
                   std::uint32_t value) {
  CanFrame f = frame_of(cob, 8);
  f.data[0] = cmd;
  put_u16(&f.data[1], index);
  f.data[3] = sub;
  put_u32(&f.data[4], value);
  return f;
}

std::uint32_t mask_bytes(std::uint32_t value, std::uint8_t size) {
  return size >= 4 || size == 0 ? value : value & ((1U << (8U * size)) - 1U);
}

}  // namespace

const char* to_string(NmtState state) {
  switch (state) {
    case NmtState::kBootUp:
      return "boot-up";
    case NmtState::kStopped:
      return "stopped";
    case NmtState::kOperational:
      return "operational";
    case NmtState::kPreOperational:
      return "pre-operational";
    case NmtState::kUnknown:
      break;
  }
  return "unknown";
}

CanFrame encode_nmt(NmtCommand command, std::uint8_t node) {
  CanFrame f = frame_of(kCobNmt, 2);
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node;
  return f;
}

std::optional<NmtRequest> decode_nmt(const CanFrame& frame) {
  if (frame.error || frame.rtr || frame.extended || frame.id != kCobNmt || frame.len != 2)
    return std::nullopt;
  switch (frame.data[0]) {
    case 0x01:
    case 0x02:
    case 0x80:
    case 0x81:
    case 0x82:
      if (frame.data[1] > 127) return std::nullopt;
      return NmtRequest{static_cast<NmtCommand>(frame.data[0]), frame.data[1]};
    default:
      return std::nullopt;
  }
}

CanFrame encode_sync() {
  return frame_of(kCobSync, 0);
}
bool is_sync(const CanFrame& frame) {
  return !frame.error && !frame.rtr && !frame.extended && frame.id == kCobSync;
}

CanFrame encode_heartbeat(std::uint8_t node, NmtState state) {
  CanFrame f = frame_of(kCobHeartbeat + node, 1);
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

std::optional<Heartbeat> decode_heartbeat(const CanFrame& frame) {
  if (frame.error || frame.rtr || frame.extended || function_of(frame.id) != kCobHeartbeat ||
      frame.len != 1 || !valid_node(node_of(frame.id)))
    return std::nullopt;
  const std::uint8_t s = frame.data[0] & 0x7F;  // bit 7 is the toggle bit of node guarding
  switch (s) {
    case 0x00:
    case 0x04:
    case 0x05:
    case 0x7F:
      return Heartbeat{node_of(frame.id), static_cast<NmtState>(s)};
    default:
      return std::nullopt;
  }
}

CanFrame encode_emcy(const Emcy& emcy) {
  CanFrame f = frame_of(kCobEmcy + emcy.node, 8);
  put_u16(&f.data[0], emcy.error_code);
  f.data[2] = emcy.error_register;
  for (std::size_t i = 0; i < 5; ++i) f.data[3 + i] = emcy.vendor[i];
  return f;
}

std::optional<Emcy> decode_emcy(const CanFrame& frame) {
  if (frame.error || frame.rtr || frame.extended || function_of(frame.id) != kCobEmcy ||
      !valid_node(node_of(frame.id)) || frame.len != 8)
    return std::nullopt;
  Emcy e;
  e.node = node_of(frame.id);
  e.error_code = get_u16(&frame.data[0]);
  e.error_register = frame.data[2];
  for (std::size_t i = 0; i < 5; ++i) e.vendor[i] = frame.data[3 + i];
  return e;
}

const char* emcy_text(std::uint16_t code) {
  if (code == 0x0000) return "error reset / no error";
  if (code == 0x8611) return "following error";
  if (code == kEmcyHeartbeatError) return "heartbeat / life guard error";
  if (code == 0x8110) return "CAN overrun";
  if (code == 0x8120) return "CAN error passive";
  if (code == 0x8140) return "recovered from bus-off";
  return emcy_class_text(emcy_class(code));
}

const char* emcy_class_text(std::uint8_t cls) {
  switch (cls) {
    case 0x00:
      return "error reset / no error";
    case 0x10:
      return "generic error";
    case 0x20:
      return "current";
    case 0x30:
      return "voltage";
    case 0x40:
      return "temperature";
    case 0x50:
      return "device hardware";
    case 0x60:
      return "device software";
    case 0x70:
      return "additional modules";
    case 0x80:
      return "monitoring";
    case 0x90:
      return "external error";
    case 0xF0:
      return "additional functions";
    case 0xFF:
      return "device specific";
    default:
      return "unknown error class";
  }
}

const char* to_string(EmcySeverity severity) {
  switch (severity) {
    case EmcySeverity::kReset:
      return "reset";
    case EmcySeverity::kWarning:
      return "warning";
    case EmcySeverity::kError:
      return "error";
  }
  return "unknown";
}

CanFrame encode_sdo_download(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                             std::uint32_t value, std::uint8_t size) {
  const std::uint8_t n = size >= 1 && size <= 4 ? size : 4;
  const auto cmd = static_cast<std::uint8_t>(0x23 | ((4 - n) << 2));  // 0x23/0x27/0x2B/0x2F
  return sdo_frame(kCobSdoRx + node, cmd, index, sub, mask_bytes(value, n));
}

CanFrame encode_sdo_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
  return sdo_frame(kCobSdoRx + node, 0x40, index, sub, 0);
}

CanFrame encode_sdo_download_reply(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
  return sdo_frame(kCobSdoTx + node, 0x60, index, sub, 0);
}

CanFrame encode_sdo_upload_reply(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                 std::uint32_t value, std::uint8_t size) {
  const std::uint8_t n = size >= 1 && size <= 4 ? size : 4;
  const auto cmd = static_cast<std::uint8_t>(0x43 | ((4 - n) << 2));  // 0x43/0x47/0x4B/0x4F
  return sdo_frame(kCobSdoTx + node, cmd, index, sub, mask_bytes(value, n));
}

CanFrame encode_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                          std::uint32_t abort_code, bool to_server) {
  return sdo_frame((to_server ? kCobSdoRx : kCobSdoTx) + node, 0x80, index, sub, abort_code);
}

std::optional<SdoMessage> decode_sdo(const CanFrame& frame) {
  const std::uint32_t fn = function_of(frame.id);
  if (frame.error || frame.rtr || frame.extended || (fn != kCobSdoRx && fn != kCobSdoTx) ||
      frame.len < 8 || !valid_node(node_of(frame.id)))
    return std::nullopt;
  const bool request = fn == kCobSdoRx;
  SdoMessage m;
  m.node = node_of(frame.id);
  m.command = frame.data[0];
  m.index = get_u16(&frame.data[1]);
  m.subindex = frame.data[3];
  const std::uint32_t raw = get_u32(&frame.data[4]);
  const std::uint8_t ccs = frame.data[0] >> 5;
  const bool expedited = (frame.data[0] & 0x02) != 0;
  const bool size_indicated = (frame.data[0] & 0x01) != 0;
  const auto size =
      static_cast<std::uint8_t>(size_indicated ? 4 - ((frame.data[0] >> 2) & 0x03) : 0);
  if (frame.data[0] == 0x80) {
    m.kind = SdoKind::kAbort;
    m.abort_code = raw;
  } else if (request && ccs == 1 && expedited) {
    m.kind = SdoKind::kDownloadRequest;
    m.size = size;
    m.value = mask_bytes(raw, size);
  } else if (request && frame.data[0] == 0x40) {
    m.kind = SdoKind::kUploadRequest;
  } else if (!request && frame.data[0] == 0x60) {
    m.kind = SdoKind::kDownloadReply;
  } else if (!request && ccs == 2 && expedited) {
    m.kind = SdoKind::kUploadReply;
    m.size = size;
    m.value = mask_bytes(raw, size);
  } else {
    m.kind = SdoKind::kUnsupported;
  }
  return m;
}

const char* sdo_abort_text(std::uint32_t code) {
  switch (code) {
    case 0x05030000:
      return "toggle bit not alternated";
    case 0x05040000:
      return "SDO protocol timed out";
    case 0x05040001:
      return "client/server command specifier not valid or unknown";
    case 0x05040002:
      return "invalid block size";
    case 0x05040005:
      return "out of memory";
    case 0x06010000:
      return "unsupported access to an object";
    case 0x06010001:
      return "attempt to read a write only object";
    case 0x06010002:
      return "attempt to write a read only object";
    case 0x06020000:
      return "object does not exist in the object dictionary";
    case 0x06040041:
      return "object cannot be mapped to the PDO";
    case 0x06040042:
      return "number and length of mapped objects exceed the PDO length";
    case 0x06040043:
      return "general parameter incompatibility";
    case 0x06060000:
      return "access failed due to a hardware error";
    case 0x06070010:
      return "data type does not match, length of service parameter does not match";
    case 0x06070012:
      return "data type does not match, length of service parameter too high";
    case 0x06070013:
      return "data type does not match, length of service parameter too low";
    case 0x06090011:
      return "sub-index does not exist";
    case 0x06090030:
      return "invalid value for parameter";
    case 0x06090031:
      return "value of parameter written too high";
    case 0x06090032:
      return "value of parameter written too low";
    case 0x08000000:
      return "general error";
    case 0x08000020:
      return "data cannot be transferred or stored to the application";
    case 0x08000021:
      return "data cannot be transferred because of local control";
    case 0x08000022:
      return "data cannot be transferred because of the present device state";
    default:
      return "unknown abort code";
  }
}

CanFrame encode_rpdo1(std::uint8_t node, const RpdoCommand& cmd) {
  CanFrame f = frame_of(kCobRpdo1 + node, 6);
  put_u16(&f.data[0], cmd.controlword);
  put_u32(&f.data[2], static_cast<std::uint32_t>(cmd.target_counts));
  return f;
}

std::optional<RpdoCommand> decode_rpdo1(const CanFrame& frame) {
  if (frame.error || frame.rtr || function_of(frame.id) != kCobRpdo1 || frame.len < 6)
    return std::nullopt;
  return RpdoCommand{get_u16(&frame.data[0]), static_cast<std::int32_t>(get_u32(&frame.data[2]))};
}

CanFrame encode_tpdo1(std::uint8_t node, const TpdoFeedback& fb) {
  CanFrame f = frame_of(kCobTpdo1 + node, 6);
  put_u16(&f.data[0], fb.statusword);
  put_u32(&f.data[2], static_cast<std::uint32_t>(fb.position_counts));
  return f;
}

std::optional<TpdoFeedback> decode_tpdo1(const CanFrame& frame) {
  if (frame.error || frame.rtr || function_of(frame.id) != kCobTpdo1 || frame.len < 6)
    return std::nullopt;
  return TpdoFeedback{get_u16(&frame.data[0]), static_cast<std::int32_t>(get_u32(&frame.data[2]))};
}

CanFrame encode_tpdo2(std::uint8_t node, std::int32_t velocity) {
  CanFrame f = frame_of(kCobTpdo2 + node, 4);
  put_u32(&f.data[0], static_cast<std::uint32_t>(velocity));
  return f;
}

std::optional<std::int32_t> decode_tpdo2(const CanFrame& frame) {
  if (frame.error || frame.rtr || function_of(frame.id) != kCobTpdo2 || frame.len < 4)
    return std::nullopt;
  return static_cast<std::int32_t>(get_u32(&frame.data[0]));
}

}  // namespace rhp::hal::canopen
