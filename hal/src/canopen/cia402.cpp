#include "rhp/hal/canopen/cia402.h"

namespace rhp::hal::canopen {

const char* to_string(Cia402State state) {
  switch (state) {
    case Cia402State::kNotReadyToSwitchOn:
      return "not ready to switch on";
    case Cia402State::kSwitchOnDisabled:
      return "switch on disabled";
    case Cia402State::kReadyToSwitchOn:
      return "ready to switch on";
    case Cia402State::kSwitchedOn:
      return "switched on";
    case Cia402State::kOperationEnabled:
      return "operation enabled";
    case Cia402State::kQuickStopActive:
      return "quick stop active";
    case Cia402State::kFaultReactionActive:
      return "fault reaction active";
    case Cia402State::kFault:
      return "fault";
    case Cia402State::kUnknown:
      break;
  }
  return "unknown";
}

Cia402State decode_statusword(std::uint16_t sw) {
  switch (sw & 0x4F) {
    case 0x00:
      return Cia402State::kNotReadyToSwitchOn;
    case 0x40:
      return Cia402State::kSwitchOnDisabled;
    case 0x0F:
      return Cia402State::kFaultReactionActive;
    case 0x08:
      return Cia402State::kFault;
    default:
      break;
  }
  switch (sw & 0x6F) {
    case 0x21:
      return Cia402State::kReadyToSwitchOn;
    case 0x23:
      return Cia402State::kSwitchedOn;
    case 0x27:
      return Cia402State::kOperationEnabled;
    case 0x07:
      return Cia402State::kQuickStopActive;
    default:
      break;
  }
  return Cia402State::kUnknown;
}

std::uint16_t encode_statusword(Cia402State state, bool limit_active) {
  std::uint16_t sw = 0;
  switch (state) {
    case Cia402State::kNotReadyToSwitchOn:
      sw = 0x0000;
      break;
    case Cia402State::kSwitchOnDisabled:
      sw = 0x0040;
      break;
    case Cia402State::kReadyToSwitchOn:
      sw = 0x0021;
      break;
    case Cia402State::kSwitchedOn:
      sw = 0x0023;
      break;
    case Cia402State::kOperationEnabled:
      sw = 0x0027;
      break;
    case Cia402State::kQuickStopActive:
      sw = 0x0007;
      break;
    case Cia402State::kFaultReactionActive:
      sw = 0x000F;
      break;
    case Cia402State::kFault:
      sw = 0x0008;
      break;
    case Cia402State::kUnknown:
      return 0x00FF;
  }
  if (state != Cia402State::kNotReadyToSwitchOn) sw |= 0x0210;  // voltage enabled, remote
  if (limit_active) sw |= 0x0800;
  return sw;
}

std::uint16_t next_controlword(Cia402State state, DriveGoal goal, bool fault_reset,
                               std::uint16_t previous_controlword) {
  using namespace controlword;
  if (state == Cia402State::kFault) {
    if (!fault_reset) return kDisableVoltage;
    return (previous_controlword & kFaultReset) != 0 ? kDisableVoltage : kFaultReset;
  }
  if (state == Cia402State::kFaultReactionActive || state == Cia402State::kNotReadyToSwitchOn ||
      state == Cia402State::kUnknown)
    return kDisableVoltage;
  switch (goal) {
    case DriveGoal::kQuickStop:
      return kQuickStop;
    case DriveGoal::kDisabled:
      switch (state) {
        case Cia402State::kOperationEnabled:
          return kSwitchOn;  // disable operation first
        case Cia402State::kSwitchedOn:
          return kShutdown;
        default:
          return kDisableVoltage;
      }
    case DriveGoal::kEnabled:
      switch (state) {
        case Cia402State::kSwitchOnDisabled:
          return kShutdown;
        case Cia402State::kReadyToSwitchOn:
          return kSwitchOn;
        case Cia402State::kSwitchedOn:
        case Cia402State::kOperationEnabled:
          return kEnableOperation;
        default:
          return kDisableVoltage;  // quick stop active: back through switch on disabled
      }
  }
  return kDisableVoltage;
}

Cia402State apply_controlword(Cia402State state, std::uint16_t cw, std::uint16_t previous_cw,
                              bool fault_cleared, std::int16_t quick_stop_option) {
  const bool reset_edge = (cw & 0x80) != 0 && (previous_cw & 0x80) == 0;
  if (state == Cia402State::kFault || state == Cia402State::kFaultReactionActive) {
    return (state == Cia402State::kFault && reset_edge && fault_cleared)
               ? Cia402State::kSwitchOnDisabled
               : state;
  }
  if ((cw & 0x80) != 0) return state;  // fault reset bit outside fault: no transition
  const bool shutdown = (cw & 0x87) == 0x06;
  const bool switch_on = (cw & 0x8F) == 0x07;
  const bool enable = (cw & 0x8F) == 0x0F;
  const bool disable_voltage = (cw & 0x82) == 0x00;
  const bool quick_stop = (cw & 0x86) == 0x02;
  switch (state) {
    case Cia402State::kSwitchOnDisabled:
      return shutdown ? Cia402State::kReadyToSwitchOn : state;
    case Cia402State::kReadyToSwitchOn:
      if (switch_on) return Cia402State::kSwitchedOn;
      if (enable) return Cia402State::kOperationEnabled;  // transitions 3 + 4 at once
      if (disable_voltage || quick_stop) return Cia402State::kSwitchOnDisabled;
      return state;
    case Cia402State::kSwitchedOn:
      if (enable) return Cia402State::kOperationEnabled;
      if (shutdown) return Cia402State::kReadyToSwitchOn;
      if (disable_voltage || quick_stop) return Cia402State::kSwitchOnDisabled;
      return state;
    case Cia402State::kOperationEnabled:
      if (switch_on) return Cia402State::kSwitchedOn;
      if (shutdown) return Cia402State::kReadyToSwitchOn;
      if (disable_voltage) return Cia402State::kSwitchOnDisabled;
      if (quick_stop) return Cia402State::kQuickStopActive;
      return state;
    case Cia402State::kQuickStopActive:
      // Stay (holding) until disable voltage; enable operation resumes only for option codes
      // 5-8 (transition 16), which stay in quick stop active after the stop.
      if (disable_voltage) return Cia402State::kSwitchOnDisabled;
      if (enable && quick_stop_option >= 5 && quick_stop_option <= 8)
        return Cia402State::kOperationEnabled;
      return state;
    default:
      return state;
  }
}

}  // namespace rhp::hal::canopen
