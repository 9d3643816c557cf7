#pragma once
// CiA 402 drive state machine: statusword decoding (the CiA 402 state masks), the master's
// controlword choice towards a goal, and the drive-side transition function used by the
// virtual arm. Pure functions.

#include <cstdint>

namespace rhp::hal::canopen {

enum class Cia402State : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  ///< statusword matches no state (or nothing received yet)
};
[[nodiscard]] const char* to_string(Cia402State state);

/// Decodes statusword 0x6041 with the masks 0x4F / 0x6F.
[[nodiscard]] Cia402State decode_statusword(std::uint16_t statusword);
/// The statusword a drive reports in `state` (bits 0-6 per CiA 402; bit 4 "voltage enabled"
/// and bit 9 "remote" set when powered; bit 11 "internal limit active" from `limit_active`).
[[nodiscard]] std::uint16_t encode_statusword(Cia402State state, bool limit_active = false);

namespace controlword {
inline constexpr std::uint16_t kDisableVoltage = 0x0000;
inline constexpr std::uint16_t kQuickStop = 0x0002;
inline constexpr std::uint16_t kShutdown = 0x0006;
inline constexpr std::uint16_t kSwitchOn = 0x0007;  ///< also "disable operation"
inline constexpr std::uint16_t kEnableOperation = 0x000F;
inline constexpr std::uint16_t kFaultReset = 0x0080;  ///< acts on the rising edge of bit 7
}  // namespace controlword

/// Quick stop option code 0x605A (CiA 402): what a drive does on the quick-stop command.
/// This project uses the two that decelerate on the quick-stop ramp (0x6085):
namespace quick_stop_option {
/// Slow down on the quick-stop ramp, then switch on disabled (drive function off: the axis is
/// held only by its brake).
inline constexpr std::int16_t kRampThenDisable = 2;
/// Slow down on the quick-stop ramp and stay in QUICK STOP ACTIVE, holding position under
/// control (the default here; transition 16 back to operation enabled is allowed).
inline constexpr std::int16_t kRampAndHold = 6;
}  // namespace quick_stop_option

/// Abort connection option code 0x6007 (CiA 402): a drive's reaction to a communication loss
/// (heartbeat consumer timeout, NMT leaving operational while enabled).
namespace abort_connection_option {
inline constexpr std::int16_t kNoAction = 0;
inline constexpr std::int16_t kFault = 1;           ///< fault signal: fault reaction, then Fault
inline constexpr std::int16_t kDisableVoltage = 2;  ///< drive function off at once (coasts)
inline constexpr std::int16_t kQuickStop = 3;       ///< quick-stop command (0x605A decides)
}  // namespace abort_connection_option

/// What the master wants a drive to be in.
enum class DriveGoal : std::uint8_t {
  kDisabled,   ///< switch on disabled, reached gracefully: OE -> switched on -> ready -> SOD
  kEnabled,    ///< operation enabled (shutdown, switch on, enable operation)
  kQuickStop,  ///< quick stop active (decelerate on the quick-stop ramp and hold)
};

/// Controlword that moves a drive in `state` one transition towards `goal`. With
/// `fault_reset` set and the drive in Fault, alternates 0x00 / 0x80 (bit 7 edge) based on
/// `previous_controlword`; a drive in fault otherwise gets 0x00.
[[nodiscard]] std::uint16_t next_controlword(Cia402State state, DriveGoal goal, bool fault_reset,
                                             std::uint16_t previous_controlword);

/// Drive side: the state after the drive receives `controlword` in `state` (CiA 402 transitions
/// 2-12, 15, 16). Fault and fault-reaction states are left only by a fault-reset edge, and only
/// if `fault_cleared`; the fault reaction itself (FRA -> Fault) is the drive's business, as is
/// the automatic end of a quick stop with option codes 1-4 (QSA -> switch on disabled once
/// stopped). Transition 16 (QSA -> operation enabled on "enable operation") exists only for
/// quick stop option codes 5-8 (`quick_stop_option`, 0x605A).
[[nodiscard]] Cia402State apply_controlword(
    Cia402State state, std::uint16_t controlword, std::uint16_t previous_controlword,
    bool fault_cleared, std::int16_t quick_stop_option = quick_stop_option::kRampAndHold);

}  // namespace rhp::hal::canopen
