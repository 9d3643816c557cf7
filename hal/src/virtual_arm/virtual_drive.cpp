#include "rhp/hal/virtual_arm/virtual_drive.h"

#include <algorithm>
#include <cmath>

namespace rhp::hal::virtual_arm {

using namespace rhp::hal::canopen;

namespace {

constexpr std::uint32_t kDeviceType = 0x00020192;     // CiA 402, servo drive
constexpr std::uint16_t kEmcyCommunication = 0x8100;  // communication, generic (NMT left op.)

std::uint32_t as_u32(std::int32_t v) {
  return static_cast<std::uint32_t>(v);
}
std::int32_t as_i32(std::uint32_t v) {
  return static_cast<std::int32_t>(v);
}

OdEntry entry(std::uint32_t value, std::uint8_t size, Access access, bool mappable = false,
              bool is_signed = false) {
  OdEntry e;
  e.value = value;
  e.size = size;
  e.access = access;
  e.mappable = mappable;
  e.is_signed = is_signed;
  return e;
}

}  // namespace

VirtualDrive::VirtualDrive(const DriveConfig& config, std::int64_t now_ns)
    : config_(config), mode_switch_ms_(config.sim.mode_switch_ms) {
  position_ = config_.sim.initial_counts;
  target_ = config_.sim.initial_counts;
  last_step_ns_ = now_ns;
  build_od();
  publish_to_od();
}

bool VirtualDrive::pdo_valid(std::uint16_t comm_index) const {
  return (od_.get(comm_index, 1) & kPdoInvalid) == 0;
}

std::uint32_t VirtualDrive::validate_pdo_cob(std::uint16_t comm_index, std::uint32_t value) const {
  if ((value & 0x20000000U) != 0 || (value & 0x1FFFF800U) != 0)
    return kAbortValueRange;  // 11-bit only
  const std::uint32_t old = od_.get(comm_index, 1);
  const bool old_valid = (old & kPdoInvalid) == 0;
  const bool new_valid = (value & kPdoInvalid) == 0;
  // CiA 301: the COB-ID of a valid PDO may not be changed; invalidate it first.
  if (old_valid && new_valid && (old & 0x7FF) != (value & 0x7FF)) return kAbortValueRange;
  return 0;
}

std::uint32_t VirtualDrive::validate_mapping_entry(std::uint16_t map_index, bool receive,
                                                   std::uint32_t e) const {
  const auto comm = static_cast<std::uint16_t>(map_index - 0x200);
  if (pdo_valid(comm) || od_.get(map_index, 0) != 0) return kAbortDeviceState;
  const auto index = static_cast<std::uint16_t>(e >> 16);
  const auto sub = static_cast<std::uint8_t>(e >> 8);
  const std::uint8_t bits = e & 0xFF;
  const OdEntry* obj = od_.find(index, sub);
  if (obj == nullptr) return kAbortNoObject;
  if (!obj->mappable) return kAbortNotMappable;
  if (receive && obj->access != Access::kRw && obj->access != Access::kWo) return kAbortNotMappable;
  if (bits != obj->size * 8) return kAbortLength;
  return 0;
}

std::uint32_t VirtualDrive::validate_mapping_count(std::uint16_t map_index, bool receive,
                                                   std::uint32_t count) const {
  const auto comm = static_cast<std::uint16_t>(map_index - 0x200);
  if (pdo_valid(comm)) return kAbortDeviceState;
  if (count > 8) return kAbortValueRange;
  std::uint32_t bits = 0;
  for (std::uint8_t s = 1; s <= count; ++s) {
    const std::uint32_t e = od_.get(map_index, s);
    const OdEntry* obj =
        od_.find(static_cast<std::uint16_t>(e >> 16), static_cast<std::uint8_t>(e >> 8));
    if (obj == nullptr || !obj->mappable) return kAbortNotMappable;
    if (receive && obj->access == Access::kRo) return kAbortNotMappable;
    bits += e & 0xFF;
  }
  return bits > 64 ? kAbortPdoLength : 0;
}

void VirtualDrive::build_od() {
  const std::uint8_t n = config_.node_id;
  od_.add(0x1000, 0, entry(kDeviceType, 4, Access::kConst));
  od_.add(0x1001, 0, entry(0, 1, Access::kRo));
  od_.add(0x1006, 0, entry(0, 4, Access::kRw));
  // Consumer heartbeat: one entry (node id << 16 | time ms); bits 24-31 reserved.
  od_.add(0x1016, 0, entry(1, 1, Access::kConst));
  OdEntry consumer = entry(0, 4, Access::kRw);
  consumer.validate = [](std::uint32_t v) -> std::uint32_t {
    if ((v & 0xFF000000U) != 0 || ((v >> 16) & 0xFF) > 127) return kAbortValueRange;
    return 0;
  };
  od_.add(0x1016, 1, consumer);
  od_.add(0x1017, 0, entry(0, 2, Access::kRw));
  od_.add(0x1018, 0, entry(1, 1, Access::kConst));
  od_.add(0x1018, 1, entry(0x00000524, 4, Access::kConst));  // vendor id (arbitrary, "rhp")
  // Four RPDOs and four TPDOs with the predefined connection set's COB-IDs. Like many real
  // drives, a few come valid out of reset with a default mapping (RPDO2: controlword + target
  // position; TPDO3: statusword): a master that does not disable what it does not use gets
  // their traffic, and their reaction to stray frames.
  struct Comm {
    std::uint16_t comm;
    std::uint32_t cob;
    bool receive;
    bool valid;
    std::uint8_t mapped;  ///< default mapping entries used
    std::uint32_t mapping[2];
  };
  const Comm comms[] = {
      {0x1400, kCobRpdo1 + n, true, false, 0, {}},
      {0x1401, kCobRpdo1 + 0x100 + n, true, true, 2, {kMapControlword, kMapTargetPosition}},
      {0x1402, kCobRpdo1 + 0x200 + n, true, false, 0, {}},
      {0x1403, kCobRpdo1 + 0x300 + n, true, false, 0, {}},
      {0x1800, kCobTpdo1 + n, false, false, 0, {}},
      {0x1801, kCobTpdo2 + n, false, false, 0, {}},
      {0x1802, kCobTpdo1 + 0x200 + n, false, true, 1, {kMapStatusword}},
      {0x1803, kCobTpdo1 + 0x300 + n, false, false, 0, {}}};
  for (const Comm& c : comms) {
    const std::uint16_t map = static_cast<std::uint16_t>(c.comm + 0x200);
    od_.add(c.comm, 0, entry(2, 1, Access::kConst));
    OdEntry cob = entry(c.valid ? c.cob : kPdoInvalid | c.cob, 4, Access::kRw);
    cob.validate = [this, comm = c.comm](std::uint32_t v) { return validate_pdo_cob(comm, v); };
    od_.add(c.comm, 1, cob);
    OdEntry type = entry(c.receive ? 0xFF : 0x01, 1, Access::kRw);
    type.validate = [receive = c.receive](std::uint32_t v) -> std::uint32_t {
      if (v <= 240) return 0;
      if (receive && v >= 254) return 0;
      return kAbortValueRange;  // this drive sends TPDOs on SYNC only
    };
    od_.add(c.comm, 2, type);
    OdEntry count = entry(c.mapped, 1, Access::kRw);
    count.validate = [this, map, receive = c.receive](std::uint32_t v) {
      return validate_mapping_count(map, receive, v);
    };
    od_.add(map, 0, count);
    for (std::uint8_t s = 1; s <= 8; ++s) {
      const std::uint32_t initial = s <= c.mapped ? c.mapping[s - 1] : 0;
      OdEntry m = entry(initial, 4, Access::kRw);
      m.validate = [this, map, receive = c.receive](std::uint32_t v) {
        return validate_mapping_entry(map, receive, v);
      };
      od_.add(map, s, m);
    }
    pdos_.push_back(PdoMap{c.comm, map, c.receive});
  }
  od_.add(0x603F, 0, entry(0, 2, Access::kRo, true));
  od_.add(0x6040, 0, entry(0, 2, Access::kRw, true));
  od_.add(0x6041, 0, entry(0, 2, Access::kRo, true));
  // Abort connection option code: 0 none, 1 fault, 2 disable voltage, 3 quick stop (no
  // manufacturer-specific negative codes here). Default 1, as many drives ship.
  OdEntry abort_connection = entry(1, 2, Access::kRw, false, true);
  abort_connection.validate = [](std::uint32_t v) { return v <= 3 ? 0U : kAbortValueRange; };
  od_.add(0x6007, 0, abort_connection);
  // Quick stop option code: this drive implements the two quick-stop-ramp codes, 2 (then switch
  // on disabled; the CiA 402 default) and 6 (stay in quick stop active). Others: value range.
  OdEntry qs_option = entry(2, 2, Access::kRw, false, true);
  qs_option.validate = [](std::uint32_t v) { return v == 2 || v == 6 ? 0U : kAbortValueRange; };
  od_.add(0x605A, 0, qs_option);
  OdEntry mode = entry(0, 1, Access::kRw, true, true);
  mode.validate = [](std::uint32_t v) { return v == 8 ? 0U : kAbortValueRange; };  // CSP only
  od_.add(0x6060, 0, mode);
  od_.add(0x6061, 0, entry(0, 1, Access::kRo, true, true));
  od_.add(0x6064, 0, entry(0, 4, Access::kRo, true, true));
  od_.add(0x6065, 0,
          entry(static_cast<std::uint32_t>(config_.sim.following_error_counts), 4, Access::kRw));
  od_.add(0x606C, 0, entry(0, 4, Access::kRo, true, true));
  od_.add(0x607A, 0, entry(as_u32(config_.sim.initial_counts), 4, Access::kRw, true, true));
  od_.add(0x607D, 0, entry(2, 1, Access::kConst));
  od_.add(0x607D, 1, entry(as_u32(config_.sim.min_counts), 4, Access::kRw, false, true));
  od_.add(0x607D, 2, entry(as_u32(config_.sim.max_counts), 4, Access::kRw, false, true));
  od_.add(0x607F, 0,
          entry(static_cast<std::uint32_t>(config_.sim.max_velocity_cps), 4, Access::kRw));
  od_.add(
      0x6085, 0,
      entry(static_cast<std::uint32_t>(std::min(config_.sim.max_accel_cps2, 4e9)), 4, Access::kRw));
}

void VirtualDrive::publish_to_od() {
  od_.set(0x6041, 0, encode_statusword(state_, limit_active_));
  od_.set(0x6064, 0, as_u32(static_cast<std::int32_t>(std::lround(position_))));
  od_.set(0x606C, 0, as_u32(static_cast<std::int32_t>(std::lround(velocity_))));
}

void VirtualDrive::boot(std::vector<CanFrame>& out, std::int64_t now_ns) {
  out.push_back(encode_heartbeat(config_.node_id, NmtState::kBootUp));
  nmt_ = NmtState::kPreOperational;
  consumer_armed_ = false;  // 0x1016 is back at its default (no entry)
  consumer_lost_ = false;
  next_heartbeat_ns_ = now_ns + std::int64_t{od_.get(0x1017)} * 1'000'000;
  rpdo_pending_ = false;
  for (PdoMap& p : pdos_) p.sync_count = 0;
}

void VirtualDrive::power_on(std::int64_t now_ns, std::vector<CanFrame>& out) {
  state_ = Cia402State::kSwitchOnDisabled;  // transition 1: automatic after self-test
  boot(out, now_ns);
  publish_to_od();
}

void VirtualDrive::reboot(std::int64_t now_ns, std::vector<CanFrame>& out) {
  od_.reset_range(0x1000, 0x9FFF);
  state_ = Cia402State::kSwitchOnDisabled;
  velocity_ = 0.0;
  fault_code_ = 0;
  last_controlword_ = 0;
  mode_due_ns_ = 0;
  boot(out, now_ns);
  publish_to_od();
}

std::int64_t VirtualDrive::next_due_ns() const {
  std::int64_t due = INT64_MAX;
  const std::uint32_t period_ms = od_.get(0x1017);
  if (period_ms != 0 && !heartbeat_stopped_) due = next_heartbeat_ns_;
  const std::int64_t consumer_ns = consumer_time_ns();
  if (consumer_armed_ && !consumer_lost_ && consumer_ns > 0)
    due = std::min(due, consumer_last_ns_ + consumer_ns + 1);
  if (mode_due_ns_ != 0) due = std::min(due, mode_due_ns_);
  return due;
}

std::int64_t VirtualDrive::consumer_time_ns() const {
  const std::uint32_t e = od_.get(0x1016, 1);
  if (((e >> 16) & 0xFF) == 0 || (e & 0xFFFF) == 0) return 0;
  return std::int64_t{e & 0xFFFF} * 1'000'000;
}

void VirtualDrive::on_heartbeat(const canopen::Heartbeat& hb, std::int64_t now_ns,
                                std::vector<CanFrame>& out) {
  const std::uint32_t e = od_.get(0x1016, 1);
  if (consumer_time_ns() == 0 || hb.node != ((e >> 16) & 0xFF)) return;
  // CiA 301: monitoring starts with the first heartbeat received after the entry was set.
  consumer_armed_ = true;
  consumer_last_ns_ = now_ns;
  if (consumer_lost_) {
    // The producer is back: the communication error is gone (the 402 state stays as the
    // reaction left it: the master has to re-enable on purpose).
    consumer_lost_ = false;
    std::uint8_t reg = static_cast<std::uint8_t>(od_.get(0x1001)) & ~kErrRegCommunication;
    if (state_ != Cia402State::kFault && state_ != Cia402State::kFaultReactionActive) reg = 0;
    od_.set(0x1001, 0, reg);
    Emcy reset;
    reset.node = config_.node_id;
    reset.error_register = reg;
    out.push_back(encode_emcy(reset));
  }
}

void VirtualDrive::check_consumer(std::int64_t now_ns, std::vector<CanFrame>& out) {
  const std::int64_t t = consumer_time_ns();
  if (!consumer_armed_ || consumer_lost_ || t == 0 || now_ns - consumer_last_ns_ <= t) return;
  consumer_lost_ = true;
  consumer_lost_at_ns_ = now_ns;
  ++consumer_timeouts_;
  // Heartbeat event (CiA 301): EMCY 0x8130 with the communication bit, then the CiA 402
  // communication-loss reaction of 0x6007.
  comm_loss_reaction(kEmcyHeartbeatError, true, out);
}

void VirtualDrive::comm_loss_reaction(std::uint16_t code, bool emcy, std::vector<CanFrame>& out) {
  const auto reaction = static_cast<std::int16_t>(od_.get(0x6007));
  const bool powered =
      state_ == Cia402State::kReadyToSwitchOn || state_ == Cia402State::kSwitchedOn ||
      state_ == Cia402State::kOperationEnabled || state_ == Cia402State::kQuickStopActive;
  if (reaction == abort_connection_option::kFault && powered) {
    od_.set(0x1001, 0, od_.get(0x1001) | kErrRegCommunication);
    enter_fault(code, out);  // sends the EMCY itself
    return;
  }
  if (emcy) {
    const auto reg =
        static_cast<std::uint8_t>(od_.get(0x1001) | kErrRegGeneric | kErrRegCommunication);
    od_.set(0x1001, 0, reg);
    Emcy e;
    e.node = config_.node_id;
    e.error_code = code;
    e.error_register = reg;
    out.push_back(encode_emcy(e));
  }
  switch (reaction) {
    case abort_connection_option::kQuickStop:
      if (state_ == Cia402State::kOperationEnabled) {
        state_ = Cia402State::kQuickStopActive;  // decelerate on the quick-stop ramp, then hold
      } else if (state_ == Cia402State::kReadyToSwitchOn || state_ == Cia402State::kSwitchedOn) {
        state_ = Cia402State::kSwitchOnDisabled;  // transitions 7 / 10 of the quick-stop command
      }
      break;
    case abort_connection_option::kDisableVoltage:
      if (state_ == Cia402State::kOperationEnabled || state_ == Cia402State::kQuickStopActive ||
          state_ == Cia402State::kReadyToSwitchOn || state_ == Cia402State::kSwitchedOn) {
        state_ = Cia402State::kSwitchOnDisabled;
        velocity_ = 0.0;
      }
      break;
    default:
      break;  // 0: no action
  }
  publish_to_od();
}

void VirtualDrive::send_emcy(std::uint16_t code, std::uint8_t error_register,
                             std::vector<CanFrame>& out) {
  Emcy e;
  e.node = config_.node_id;
  e.error_code = code;
  e.error_register = error_register;
  out.push_back(encode_emcy(e));
}

void VirtualDrive::handle(const CanFrame& frame, std::int64_t now_ns, std::vector<CanFrame>& out) {
  if (frame.error || frame.extended || frame.rtr) return;
  if (const auto nmt = decode_nmt(frame)) {
    if (nmt->node == 0 || nmt->node == config_.node_id) handle_nmt(*nmt, now_ns, out);
    return;
  }
  if (function_of(frame.id) == kCobHeartbeat) {
    // Heartbeat consumption runs in every NMT state (error control is NMT-level).
    if (const auto hb = decode_heartbeat(frame)) on_heartbeat(*hb, now_ns, out);
    return;
  }
  if (nmt_ == NmtState::kStopped) return;  // stopped: NMT and heartbeat only
  if (is_sync(frame)) {
    if (nmt_ == NmtState::kOperational) on_sync(now_ns, out);
    return;
  }
  if (node_of(frame.id) != config_.node_id) return;
  if (function_of(frame.id) == kCobSdoRx) {
    if (const auto msg = decode_sdo(frame)) {
      if (!sdo_silent_) handle_sdo(*msg, now_ns, out);
    }
    return;
  }
  if (nmt_ == NmtState::kOperational) handle_rpdo(frame);
}

void VirtualDrive::handle_nmt(const NmtRequest& req, std::int64_t now_ns,
                              std::vector<CanFrame>& out) {
  const NmtState before = nmt_;
  switch (req.command) {
    case NmtCommand::kStart:
      nmt_ = NmtState::kOperational;
      break;
    case NmtCommand::kStop:
      nmt_ = NmtState::kStopped;
      break;
    case NmtCommand::kEnterPreOperational:
      nmt_ = NmtState::kPreOperational;
      break;
    case NmtCommand::kResetNode:
      reboot(now_ns, out);
      break;
    case NmtCommand::kResetCommunication:
      od_.reset_range(0x1000, 0x1FFF);
      boot(out, now_ns);
      break;
  }
  // Communication loss reaction (0x6007): leaving operational while enabled.
  if (before == NmtState::kOperational && nmt_ != NmtState::kOperational &&
      state_ == Cia402State::kOperationEnabled)
    comm_loss_reaction(kEmcyCommunication, false, out);
  publish_to_od();
}

void VirtualDrive::handle_sdo(const SdoMessage& msg, std::int64_t now_ns,
                              std::vector<CanFrame>& out) {
  const std::uint8_t n = config_.node_id;
  switch (msg.kind) {
    case SdoKind::kDownloadRequest: {
      const std::uint32_t abort = od_.write(msg.index, msg.subindex, msg.value, msg.size);
      if (abort != 0) {
        out.push_back(encode_sdo_abort(n, msg.index, msg.subindex, abort, false));
        return;
      }
      if (msg.index == 0x6060) {
        // The new mode becomes active (and shows in 0x6061) mode_switch_ms later.
        if (mode_switch_ms_ <= 0) {
          od_.set(0x6061, 0, od_.get(0x6060));
          mode_due_ns_ = 0;
        } else {
          mode_due_ns_ = now_ns + std::int64_t{mode_switch_ms_} * 1'000'000;
        }
      }
      if (msg.index == 0x1017) next_heartbeat_ns_ = 0;  // restart the producer with the new time
      if (msg.index == 0x1016) {
        consumer_armed_ = false;  // a new entry: monitoring starts with its first heartbeat
        consumer_lost_ = false;
      }
      out.push_back(encode_sdo_download_reply(n, msg.index, msg.subindex));
      if (msg.index == 0x6040) {
        apply_controlword(static_cast<std::uint16_t>(od_.get(0x6040)), now_ns, out);
      }
      return;
    }
    case SdoKind::kUploadRequest: {
      publish_to_od();
      std::uint32_t abort = 0;
      const std::uint32_t value = od_.read(msg.index, msg.subindex, abort);
      if (abort != 0) {
        out.push_back(encode_sdo_abort(n, msg.index, msg.subindex, abort, false));
        return;
      }
      out.push_back(encode_sdo_upload_reply(n, msg.index, msg.subindex, value,
                                            od_.find(msg.index, msg.subindex)->size));
      return;
    }
    case SdoKind::kAbort:
      return;  // client gave up: nothing in flight for expedited transfers
    default:
      out.push_back(encode_sdo_abort(n, msg.index, msg.subindex, kAbortCommand, false));
      return;
  }
}

void VirtualDrive::handle_rpdo(const CanFrame& frame) {
  for (const PdoMap& p : pdos_) {
    if (!p.receive) continue;
    const std::uint32_t cob = od_.get(p.comm_index, 1);
    if ((cob & kPdoInvalid) != 0 || (cob & 0x7FF) != frame.id) continue;
    std::uint32_t bits = 0;
    for (std::uint8_t s = 1; s <= od_.get(p.map_index, 0); ++s)
      bits += od_.get(p.map_index, s) & 0xFF;
    if (frame.len * 8U < bits) return;  // too short: ignored (a real drive would send EMCY 0x8210)
    std::copy(frame.data.begin(), frame.data.end(), pending_data_);
    pending_map_index_ = p.map_index;
    rpdo_pending_ = true;  // synchronous RPDO: acted upon at the next SYNC
    return;
  }
}

void VirtualDrive::on_sync(std::int64_t now_ns, std::vector<CanFrame>& out) {
  if (rpdo_pending_) {
    rpdo_pending_ = false;
    std::uint32_t bit = 0;
    bool has_cw = false;
    for (std::uint8_t s = 1; s <= od_.get(pending_map_index_, 0); ++s) {
      const std::uint32_t e = od_.get(pending_map_index_, s);
      const std::uint32_t bytes = (e & 0xFF) / 8;
      std::uint32_t value = 0;
      for (std::uint32_t b = 0; b < bytes; ++b)
        value |= static_cast<std::uint32_t>(pending_data_[bit / 8 + b]) << (8 * b);
      bit += e & 0xFF;
      const auto index = static_cast<std::uint16_t>(e >> 16);
      od_.set(index, static_cast<std::uint8_t>(e >> 8), value);
      has_cw = has_cw || index == 0x6040;
    }
    target_ = as_i32(od_.get(0x607A));
    if (has_cw) apply_controlword(static_cast<std::uint16_t>(od_.get(0x6040)), now_ns, out);
  }
  step_dynamics(now_ns, out);
  publish_to_od();
  for (PdoMap& p : pdos_) {
    if (p.receive) continue;
    const std::uint32_t cob = od_.get(p.comm_index, 1);
    const std::uint32_t type = od_.get(p.comm_index, 2);
    if ((cob & kPdoInvalid) != 0 || type == 0 || type > 240) continue;
    if (++p.sync_count < type) continue;
    p.sync_count = 0;
    CanFrame f;
    f.id = cob & 0x7FF;
    std::uint32_t bit = 0;
    for (std::uint8_t s = 1; s <= od_.get(p.map_index, 0); ++s) {
      const std::uint32_t e = od_.get(p.map_index, s);
      const std::uint32_t value =
          od_.get(static_cast<std::uint16_t>(e >> 16), static_cast<std::uint8_t>(e >> 8));
      for (std::uint32_t b = 0; b < (e & 0xFF) / 8; ++b)
        f.data[bit / 8 + b] = static_cast<std::uint8_t>(value >> (8 * b));
      bit += e & 0xFF;
    }
    f.len = static_cast<std::uint8_t>(bit / 8);
    out.push_back(f);
  }
}

void VirtualDrive::apply_controlword(std::uint16_t cw, std::int64_t now_ns,
                                     std::vector<CanFrame>& out) {
  const Cia402State before = state_;
  state_ = canopen::apply_controlword(state_, cw, last_controlword_, /*fault_cleared=*/true,
                                      static_cast<std::int16_t>(od_.get(0x605A)));
  last_controlword_ = cw;
  if (before == Cia402State::kFault && state_ == Cia402State::kSwitchOnDisabled) {
    fault_code_ = 0;
    od_.set(0x603F, 0, 0);
    od_.set(0x1001, 0, 0);
    Emcy reset;
    reset.node = config_.node_id;
    out.push_back(encode_emcy(reset));  // "error reset / no error"
  }
  if (state_ == Cia402State::kOperationEnabled && before != Cia402State::kOperationEnabled) {
    // Enabling in CSP: hold where the joint is until the first target arrives.
    if (before != Cia402State::kQuickStopActive)
      target_ = static_cast<std::int32_t>(std::lround(position_));
    last_step_ns_ = now_ns;
  }
  publish_to_od();
}

void VirtualDrive::enter_fault(std::uint16_t code, std::vector<CanFrame>& out) {
  if (state_ == Cia402State::kFault || state_ == Cia402State::kFaultReactionActive) return;
  state_ = Cia402State::kFaultReactionActive;
  fault_code_ = code;
  od_.set(0x603F, 0, code);
  od_.set(0x1001, 0, od_.get(0x1001) | kErrRegGeneric);
  Emcy e;
  e.node = config_.node_id;
  e.error_code = code;
  e.error_register = static_cast<std::uint8_t>(od_.get(0x1001));
  out.push_back(encode_emcy(e));
  publish_to_od();
}

void VirtualDrive::inject_fault(std::uint16_t code, std::int64_t now_ns,
                                std::vector<CanFrame>& out) {
  step_dynamics(now_ns, out);
  enter_fault(code, out);
}

void VirtualDrive::step_dynamics(std::int64_t now_ns, std::vector<CanFrame>& out) {
  const double dt = std::clamp(static_cast<double>(now_ns - last_step_ns_) * 1e-9, 0.0, 0.1);
  last_step_ns_ = now_ns;
  const DriveSimConfig& sim = config_.sim;
  const double lo = static_cast<std::int32_t>(od_.get(0x607D, 1));
  const double hi = static_cast<std::int32_t>(od_.get(0x607D, 2));
  const double amax = sim.max_accel_cps2;
  const double dv_max = amax * dt;
  switch (state_) {
    case Cia402State::kOperationEnabled: {
      const double target = std::clamp(static_cast<double>(target_), lo, hi);
      limit_active_ = target != static_cast<double>(target_);
      const double err = target - position_;
      double v_des = sim.lag_s > 0.0 ? err / sim.lag_s : (dt > 0.0 ? err / dt : 0.0);
      v_des = std::clamp(v_des, -sim.max_velocity_cps, sim.max_velocity_cps);
      velocity_ += std::clamp(v_des - velocity_, -dv_max, dv_max);
      double step = velocity_ * dt;
      if ((err > 0 && step > err) || (err < 0 && step < err))
        step = err;  // no overshoot in one step
      position_ += step;
      if (std::abs(target - position_) > static_cast<double>(od_.get(0x6065)))
        enter_fault(0x8611, out);
      break;
    }
    case Cia402State::kQuickStopActive: {
      // Quick-stop ramp 0x6085, then hold the position reached (option 6) or switch on
      // disabled (option 2).
      const double qs_decel = static_cast<double>(od_.get(0x6085));
      const double dv = (qs_decel > 0.0 ? qs_decel : amax) * dt;
      velocity_ = velocity_ > 0 ? std::max(0.0, velocity_ - dv) : std::min(0.0, velocity_ + dv);
      position_ += velocity_ * dt;
      if (velocity_ == 0.0 &&
          static_cast<std::int16_t>(od_.get(0x605A)) == quick_stop_option::kRampThenDisable)
        state_ = Cia402State::kSwitchOnDisabled;
      break;
    }
    case Cia402State::kFaultReactionActive:
      velocity_ =
          velocity_ > 0 ? std::max(0.0, velocity_ - dv_max) : std::min(0.0, velocity_ + dv_max);
      position_ += velocity_ * dt;
      if (velocity_ == 0.0) state_ = Cia402State::kFault;
      break;
    default:
      velocity_ = 0.0;
      break;
  }
  if (position_ < lo || position_ > hi) {
    position_ = std::clamp(position_, lo, hi);
    velocity_ = 0.0;
  }
}

void VirtualDrive::tick(std::int64_t now_ns, std::vector<CanFrame>& out) {
  step_dynamics(now_ns, out);
  check_consumer(now_ns, out);
  if (mode_due_ns_ != 0 && now_ns >= mode_due_ns_) {
    od_.set(0x6061, 0, od_.get(0x6060));
    mode_due_ns_ = 0;
  }
  publish_to_od();
  const std::uint32_t period_ms = od_.get(0x1017);
  if (period_ms == 0 || heartbeat_stopped_) return;
  const std::int64_t period_ns = std::int64_t{period_ms} * 1'000'000;
  if (now_ns >= next_heartbeat_ns_) {
    out.push_back(encode_heartbeat(config_.node_id, nmt_));
    next_heartbeat_ns_ = (now_ns - next_heartbeat_ns_ > period_ns) ? now_ns + period_ns
                                                                   : next_heartbeat_ns_ + period_ns;
  }
}

}  // namespace rhp::hal::virtual_arm
