#pragma once
// SocketCAN raw socket transport (Linux PF_CAN/CAN_RAW), e.g. on can0 or vcan0.
//
// The socket is non-blocking; error frames of every class are enabled (CAN_RAW_ERR_FILTER) and
// decoded; a received frame is stamped with CLOCK_MONOTONIC when it is read (the kernel's
// SO_TIMESTAMPNS stamps are CLOCK_REALTIME, which steps, so they are not used); socket
// receive-queue drops are reported by the kernel (SO_RXQ_OVFL) and counted in rx_dropped;
// ENOBUFS on send (the interface's tx queue is full) is counted in tx_dropped, never retried.

#include <string>
#include <vector>

#include "rhp/hal/can/bus.h"

namespace rhp::hal::can {

class SocketCanBus final : public CanBus {
 public:
  /// Opens and binds a raw socket on `iface`. Throws CanError naming the interface and errno.
  explicit SocketCanBus(const std::string& iface);
  ~SocketCanBus() override;

  [[nodiscard]] SendStatus send(const CanFrame& frame) noexcept override;
  [[nodiscard]] bool receive(CanFrame& out) noexcept override;
  [[nodiscard]] bool wait_readable(int timeout_ms) noexcept override;
  void set_filters(const std::vector<CanFilter>& filters) override;
  [[nodiscard]] const std::string& name() const override { return iface_; }
  [[nodiscard]] bool is_loopback() const override { return false; }

 private:
  std::string iface_;
  int fd_ = -1;
  std::uint32_t last_drop_count_ = 0;  ///< last SO_RXQ_OVFL value seen
};

}  // namespace rhp::hal::can
