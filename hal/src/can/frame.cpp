#include "rhp/hal/can/frame.h"

#include <linux/can/error.h>

#include <algorithm>

namespace rhp::hal::can {

CanFrame make_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  CanFrame frame;
  frame.id = id;
  frame.len = static_cast<std::uint8_t>(std::min<std::size_t>(bytes.size(), 8));
  std::copy_n(bytes.begin(), frame.len, frame.data.begin());
  return frame;
}

CanErrorInfo decode_error_frame(const CanFrame& frame) {
  CanErrorInfo info;
  if (!frame.error) return info;
  const std::uint32_t cls = frame.id;
  info.tx_timeout = (cls & CAN_ERR_TX_TIMEOUT) != 0;
  info.lost_arbitration = (cls & CAN_ERR_LOSTARB) != 0;
  info.protocol_violation = (cls & CAN_ERR_PROT) != 0;
  info.no_ack = (cls & CAN_ERR_ACK) != 0;
  info.bus_off = (cls & CAN_ERR_BUSOFF) != 0;
  info.bus_error = (cls & CAN_ERR_BUSERROR) != 0;
  info.restarted = (cls & CAN_ERR_RESTARTED) != 0;
  if ((cls & CAN_ERR_CRTL) != 0) {
    const std::uint8_t ctrl = frame.data[1];
    info.rx_overflow = (ctrl & CAN_ERR_CRTL_RX_OVERFLOW) != 0;
    info.tx_overflow = (ctrl & CAN_ERR_CRTL_TX_OVERFLOW) != 0;
    info.error_warning = (ctrl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0;
    info.error_passive = (ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0;
    info.error_active = (ctrl & CAN_ERR_CRTL_ACTIVE) != 0;
  }
  info.tx_error_count = frame.data[6];
  info.rx_error_count = frame.data[7];
  return info;
}

std::string describe(const CanErrorInfo& info) {
  std::string out;
  auto add = [&out](bool flag, const char* text) {
    if (!flag) return;
    if (!out.empty()) out += ' ';
    out += text;
  };
  add(info.bus_off, "bus-off");
  add(info.error_passive, "error-passive");
  add(info.error_warning, "error-warning");
  add(info.rx_overflow, "rx-overflow");
  add(info.tx_overflow, "tx-overflow");
  add(info.restarted, "restarted");
  add(info.error_active, "error-active");
  add(info.tx_timeout, "tx-timeout");
  add(info.lost_arbitration, "lost-arbitration");
  add(info.protocol_violation, "protocol-violation");
  add(info.no_ack, "no-ack");
  add(info.bus_error, "bus-error");
  if (out.empty()) out = "error frame";
  out += " (tec " + std::to_string(info.tx_error_count) + " rec " +
         std::to_string(info.rx_error_count) + ")";
  return out;
}

}  // namespace rhp::hal::can
