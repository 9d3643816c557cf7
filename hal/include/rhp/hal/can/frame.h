#pragma once
// Classic CAN frames as the rest of rhp sees them, independent of the transport (SocketCAN or
// the loopback bus), and the decoding of SocketCAN error frames.

#include <array>
#include <cstdint>
#include <string>

namespace rhp::hal::can {

/// One classic CAN 2.0 frame. `id` holds the 11-bit (or, with `extended`, 29-bit) identifier
/// without any flag bits. For an error frame (`error` set) `id` holds the CAN_ERR_* class bits of
/// linux/can/error.h and `data` their details (see decode_error_frame).
struct CanFrame {
  std::uint32_t id = 0;
  std::uint8_t len = 0;  ///< data length code, 0..8
  bool extended = false;
  bool rtr = false;
  bool error = false;
  std::array<std::uint8_t, 8> data{};
  /// Receive time: CLOCK_MONOTONIC in ns when the transport read the frame. 0 on frames built
  /// for sending. (The CAN log stamps the frames it records itself, on its clock: can_log.h.)
  std::int64_t timestamp_ns = 0;
};

/// Builds a data frame; `len` is clamped to 8.
CanFrame make_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes);

/// Receive filter with SocketCAN semantics: a frame matches when (frame.id & mask) == (id & mask).
/// Filters apply to data frames only; error frames are always delivered.
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
};

[[nodiscard]] inline bool matches(const CanFilter& filter, const CanFrame& frame) {
  return (frame.id & filter.mask) == (filter.id & filter.mask);
}

/// What an error frame says about the controller and the bus.
struct CanErrorInfo {
  bool bus_off = false;
  bool error_passive = false;  ///< rx or tx error counter >= 128
  bool error_warning = false;  ///< rx or tx error counter >= 96
  bool rx_overflow = false;    ///< controller receive buffer overflow (frames lost)
  bool tx_overflow = false;
  bool restarted = false;     ///< controller restarted after bus-off
  bool error_active = false;  ///< controller back to error active (CAN_ERR_CRTL_ACTIVE)
  bool tx_timeout = false;
  bool lost_arbitration = false;
  bool protocol_violation = false;
  bool no_ack = false;
  bool bus_error = false;
  std::uint8_t tx_error_count = 0;
  std::uint8_t rx_error_count = 0;
};

/// Decodes a SocketCAN error frame (frame.error must be set; otherwise returns all-false).
[[nodiscard]] CanErrorInfo decode_error_frame(const CanFrame& frame);
/// Short human-readable text, e.g. "bus-off" or "error-passive rx-overflow (tec 130 rec 0)".
[[nodiscard]] std::string describe(const CanErrorInfo& info);

}  // namespace rhp::hal::can
