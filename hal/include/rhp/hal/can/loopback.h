#pragma once
// In-host loopback CAN bus for machines without CAN support: the same frames between threads and
// processes of one host (one network namespace), carried by Unix SOCK_SEQPACKET sockets in the
// abstract namespace ("\0rhp-canloop:<bus>:<slot>": nothing on disk, released when a process
// dies). Each participant listens on its slot and holds one connection to every other
// participant; one 16-byte record per frame. (Datagram sockets would be simpler but their
// receive queue is limited to net.unix.max_dgram_qlen frames, 10 by default: too few.)
//
// Semantics follow a CAN wire with SocketCAN's default loopback: every frame sent reaches every
// other participant of the same bus name (not the sender), in send order per sender; receive
// filters work as on SocketCAN; error frames (frame.error) may be sent to emulate a controller
// error for tests and are always delivered. There is no arbitration, no bit timing and no
// bitrate: timing tests on it say nothing about a real bus.
//
// At most kMaxParticipants participants per bus. A participant that joins connects to all
// present ones and receives every frame sent after its constructor returns; one that leaves is
// dropped by its peers on their next send or receive. A peer whose queue is full loses the frame
// (counted in the sender's tx_dropped), as a slow SocketCAN reader would.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rhp/hal/can/bus.h"

namespace rhp::hal::can {

class LoopbackBus final : public CanBus {
 public:
  static constexpr int kMaxParticipants = 16;

  /// Joins bus `bus_name` (the part after "loop:"). Throws CanError if the bus is full.
  explicit LoopbackBus(const std::string& bus_name);
  ~LoopbackBus() override;

  [[nodiscard]] SendStatus send(const CanFrame& frame) noexcept override;
  [[nodiscard]] bool receive(CanFrame& out) noexcept override;
  [[nodiscard]] bool wait_readable(int timeout_ms) noexcept override;
  void set_filters(const std::vector<CanFilter>& filters) override;
  [[nodiscard]] const std::string& name() const override { return name_; }
  [[nodiscard]] bool is_loopback() const override { return true; }

 private:
  void accept_pending() noexcept;
  void add_connection(int fd) noexcept;
  void drop_connection(std::size_t index) noexcept;

  std::string name_;
  int listen_fd_ = -1;
  int slot_ = -1;
  std::array<int, kMaxParticipants> conns_{};  ///< connected peers, -1 = unused
  std::size_t next_read_ = 0;                  ///< round-robin start over conns_
  std::array<CanFilter, 32> filters_{};
  std::size_t filter_count_ = 0;
};

}  // namespace rhp::hal::can
