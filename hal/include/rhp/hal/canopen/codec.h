#pragma once
// CANopen (CiA 301) frame codec shared by the master and the virtual arm's drive side.
// Pure functions, no allocation, no I/O. Constants: CiA 301 and CiA 402.

#include <array>
#include <cstdint>
#include <optional>

#include "rhp/hal/can/frame.h"

namespace rhp::hal::canopen {

using can::CanFrame;

// COB-ID function codes (add the node id 1..127).
inline constexpr std::uint32_t kCobNmt = 0x000;
inline constexpr std::uint32_t kCobSync = 0x080;
inline constexpr std::uint32_t kCobEmcy = 0x080;
inline constexpr std::uint32_t kCobTpdo1 = 0x180;
inline constexpr std::uint32_t kCobRpdo1 = 0x200;
inline constexpr std::uint32_t kCobSdoTx = 0x580;  ///< server -> client (drive answers)
inline constexpr std::uint32_t kCobSdoRx = 0x600;  ///< client -> server (master asks)
inline constexpr std::uint32_t kCobHeartbeat = 0x700;
inline constexpr std::uint32_t kFunctionMask = 0x780;
inline constexpr std::uint32_t kNodeMask = 0x07F;
/// Bit 31 of a PDO COB-ID entry (0x1400/0x1800 sub 1): PDO not valid.
inline constexpr std::uint32_t kPdoInvalid = 0x80000000U;

[[nodiscard]] constexpr std::uint8_t node_of(std::uint32_t cob_id) {
  return static_cast<std::uint8_t>(cob_id & kNodeMask);
}
[[nodiscard]] constexpr std::uint32_t function_of(std::uint32_t cob_id) {
  return cob_id & kFunctionMask;
}

enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};

/// NMT state as carried in the heartbeat byte.
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
  kUnknown = 0xFF,  ///< not a CANopen value: nothing heard yet
};
[[nodiscard]] const char* to_string(NmtState state);

struct NmtRequest {
  NmtCommand command;
  std::uint8_t node;  ///< 0 = all nodes
};

[[nodiscard]] CanFrame encode_nmt(NmtCommand command, std::uint8_t node);
[[nodiscard]] std::optional<NmtRequest> decode_nmt(const CanFrame& frame);
[[nodiscard]] CanFrame encode_sync();
[[nodiscard]] bool is_sync(const CanFrame& frame);

[[nodiscard]] CanFrame encode_heartbeat(std::uint8_t node, NmtState state);
struct Heartbeat {
  std::uint8_t node;
  NmtState state;
};
[[nodiscard]] std::optional<Heartbeat> decode_heartbeat(const CanFrame& frame);

/// Emergency message (CiA 301 §7.2.7): error code 0x0000 means "error reset / no error".
struct Emcy {
  std::uint8_t node = 0;
  std::uint16_t error_code = 0;
  std::uint8_t error_register = 0;  ///< object 0x1001
  std::array<std::uint8_t, 5> vendor{};
};
[[nodiscard]] CanFrame encode_emcy(const Emcy& emcy);
[[nodiscard]] std::optional<Emcy> decode_emcy(const CanFrame& frame);
/// Short text for the error code: a few well-known codes by name, else the class of its high
/// byte (CiA 301 table), e.g. 0x8611 -> "following error", 0x5530 -> "device hardware",
/// 0xFF01 -> "device specific".
[[nodiscard]] const char* emcy_text(std::uint16_t error_code);
/// The CiA 301 class of an error code, by its high byte: 0x00 no error / reset, 0x10 generic,
/// 0x20 current, 0x30 voltage, 0x40 temperature, 0x50 device hardware, 0x60 device software,
/// 0x70 additional modules, 0x80 monitoring (communication, control), 0x90 external error,
/// 0xF0 additional functions, 0xFF device specific. Returns the class byte (0x00, 0x10, ...,
/// 0xF0, 0xFF).
[[nodiscard]] constexpr std::uint8_t emcy_class(std::uint16_t error_code) {
  const auto high = static_cast<std::uint8_t>(error_code >> 8);
  return high == 0xFF ? 0xFF : static_cast<std::uint8_t>(high & 0xF0);
}
[[nodiscard]] const char* emcy_class_text(std::uint8_t emcy_class);

// Error register 0x1001 bits (CiA 301 §7.5.2.2). A device sets bit 0 whenever any error is
// present, plus the bit of the error's kind.
inline constexpr std::uint8_t kErrRegGeneric = 0x01;
inline constexpr std::uint8_t kErrRegCurrent = 0x02;
inline constexpr std::uint8_t kErrRegVoltage = 0x04;
inline constexpr std::uint8_t kErrRegTemperature = 0x08;
inline constexpr std::uint8_t kErrRegCommunication = 0x10;
inline constexpr std::uint8_t kErrRegDeviceProfile = 0x20;
inline constexpr std::uint8_t kErrRegManufacturer = 0x80;  ///< bit 6 is reserved
/// Bits 0-5: the standard error kinds. Any of them set means the device is in an error state.
inline constexpr std::uint8_t kErrRegStandardErrors = 0x3F;

/// What the master makes of an emergency message. The policy (documented in config/cell.yaml):
///  * kReset: error code class 0x00 (0x0000 "error reset / no error", 0x00xx): the device
///    reports an error gone. Logged; never a fault.
///  * kError: any other code with one of error register bits 0-5 set (generic, current,
///    voltage, temperature, communication, device profile): the device is in an error state.
///    Stops the cell (quick stop of every drive), whatever the class.
///  * kWarning: any other code while error register bits 0-5 are all clear (register 0x00, or
///    only the manufacturer-specific bit 7 / reserved bit 6): by CiA 301 the device has no error
///    active, it only signals a condition (e.g. a temperature pre-warning). Logged with code,
///    class and register, counted per drive; does not stop the cell. A drive that really stops
///    on it still trips the 402-state supervision (fault statusword, left operation enabled).
enum class EmcySeverity : std::uint8_t { kReset, kWarning, kError };
[[nodiscard]] constexpr EmcySeverity classify_emcy(std::uint16_t error_code,
                                                   std::uint8_t error_register) {
  if (emcy_class(error_code) == 0x00) return EmcySeverity::kReset;
  return (error_register & kErrRegStandardErrors) != 0 ? EmcySeverity::kError
                                                       : EmcySeverity::kWarning;
}
[[nodiscard]] const char* to_string(EmcySeverity severity);

// Heartbeat / life guard error (CiA 301): a monitored heartbeat was not received in time.
inline constexpr std::uint16_t kEmcyHeartbeatError = 0x8130;

/// Consumer heartbeat time entry 0x1016 sub 1..n: bits 16-23 node id, bits 0-15 time in ms
/// (bits 24-31 reserved, 0). Node id 0 or time 0: the entry is not used.
[[nodiscard]] constexpr std::uint32_t encode_consumer_heartbeat(std::uint8_t node,
                                                                std::uint16_t time_ms) {
  return (static_cast<std::uint32_t>(node) << 16) | time_ms;
}

// ---- SDO, expedited transfers only (segmented/block transfers are answered with an abort) ----

enum class SdoKind : std::uint8_t {
  kDownloadRequest,  ///< client writes (0x23/0x27/0x2B/0x2F, or 0x22 size not indicated)
  kDownloadReply,    ///< 0x60
  kUploadRequest,    ///< 0x40
  kUploadReply,      ///< 0x43/0x47/0x4B/0x4F (or 0x42 size not indicated)
  kAbort,            ///< 0x80
  kUnsupported,      ///< any other command specifier (segmented, block, ...)
};

struct SdoMessage {
  SdoKind kind = SdoKind::kUnsupported;
  std::uint8_t node = 0;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t value = 0;  ///< data (download request, upload reply), little-endian decoded
  std::uint8_t size = 0;    ///< 1..4 data bytes; 0 = size not indicated
  std::uint32_t abort_code = 0;
  std::uint8_t command = 0;  ///< raw byte 0
};

[[nodiscard]] CanFrame encode_sdo_download(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                           std::uint32_t value, std::uint8_t size);
[[nodiscard]] CanFrame encode_sdo_upload_request(std::uint8_t node, std::uint16_t index,
                                                 std::uint8_t sub);
[[nodiscard]] CanFrame encode_sdo_download_reply(std::uint8_t node, std::uint16_t index,
                                                 std::uint8_t sub);
[[nodiscard]] CanFrame encode_sdo_upload_reply(std::uint8_t node, std::uint16_t index,
                                               std::uint8_t sub, std::uint32_t value,
                                               std::uint8_t size);
/// `to_server` true: client -> server (0x600+n); false: server -> client (0x580+n).
[[nodiscard]] CanFrame encode_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                        std::uint32_t abort_code, bool to_server);
/// Decodes a frame on 0x600+n (request) or 0x580+n (reply); nullopt for other COB-IDs or a
/// frame shorter than 8 bytes.
[[nodiscard]] std::optional<SdoMessage> decode_sdo(const CanFrame& frame);

// Abort codes (CiA 301 §7.2.4.3.17) used here.
inline constexpr std::uint32_t kAbortToggle = 0x05030000;
inline constexpr std::uint32_t kAbortTimeout = 0x05040000;
inline constexpr std::uint32_t kAbortCommand = 0x05040001;
inline constexpr std::uint32_t kAbortUnsupportedAccess = 0x06010000;
inline constexpr std::uint32_t kAbortWriteOnly = 0x06010001;
inline constexpr std::uint32_t kAbortReadOnly = 0x06010002;
inline constexpr std::uint32_t kAbortNoObject = 0x06020000;
inline constexpr std::uint32_t kAbortNotMappable = 0x06040041;
inline constexpr std::uint32_t kAbortPdoLength = 0x06040042;
inline constexpr std::uint32_t kAbortLength = 0x06070010;
inline constexpr std::uint32_t kAbortNoSubindex = 0x06090011;
inline constexpr std::uint32_t kAbortValueRange = 0x06090030;
inline constexpr std::uint32_t kAbortGeneral = 0x08000000;
inline constexpr std::uint32_t kAbortDeviceState = 0x08000022;
inline constexpr std::uint32_t kAbortParameterIncompatible = 0x06040043;
/// Text for an abort code, e.g. 0x06020000 -> "object does not exist in the object dictionary";
/// unknown codes give "unknown abort code".
[[nodiscard]] const char* sdo_abort_text(std::uint32_t code);

// ---- little-endian helpers for PDO payloads ----
inline void put_u16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
inline void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
[[nodiscard]] inline std::uint16_t get_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
[[nodiscard]] inline std::uint32_t get_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

// ---- the PDO layout this project configures (one RPDO, one TPDO per drive) ----
// RPDO1: controlword 0x6040 (u16) + target position 0x607A (i32)            = 6 bytes.
// TPDO1: statusword 0x6041 (u16) + position actual 0x6064 (i32)
//        + velocity actual 0x606C (i32)                                       = 10 bytes > 8!
// A classic frame holds 8 bytes, so the TPDO carries velocity actual as the low 16 bits would
// lose range; instead TPDO1 maps statusword + position actual (6 bytes) and TPDO2 velocity
// actual (4 bytes). Both are sent on every SYNC.
inline constexpr std::uint32_t kCobTpdo2 = 0x280;
inline constexpr std::uint32_t kMapControlword = 0x60400010;
inline constexpr std::uint32_t kMapTargetPosition = 0x607A0020;
inline constexpr std::uint32_t kMapStatusword = 0x60410010;
inline constexpr std::uint32_t kMapPositionActual = 0x60640020;
inline constexpr std::uint32_t kMapVelocityActual = 0x606C0020;

struct RpdoCommand {
  std::uint16_t controlword = 0;
  std::int32_t target_counts = 0;
};
struct TpdoFeedback {
  std::uint16_t statusword = 0;
  std::int32_t position_counts = 0;
};
[[nodiscard]] CanFrame encode_rpdo1(std::uint8_t node, const RpdoCommand& cmd);
[[nodiscard]] std::optional<RpdoCommand> decode_rpdo1(const CanFrame& frame);
[[nodiscard]] CanFrame encode_tpdo1(std::uint8_t node, const TpdoFeedback& fb);
[[nodiscard]] std::optional<TpdoFeedback> decode_tpdo1(const CanFrame& frame);
[[nodiscard]] CanFrame encode_tpdo2(std::uint8_t node, std::int32_t velocity_counts_per_s);
[[nodiscard]] std::optional<std::int32_t> decode_tpdo2(const CanFrame& frame);

}  // namespace rhp::hal::canopen
