#pragma once
// The CAN transport interface and how a bus is opened from an interface name.
//
// Threading contract: one CanBus object is used by one thread at a time (send, receive and
// wait_readable are not synchronised against each other). stats() may be read from any thread.
// Open one bus object per thread that needs the bus (e.g. the real-time PDO path and the non-RT
// SDO path each own one): on SocketCAN each is its own socket and each sees the frames the other
// sends, exactly as two nodes on a wire would.
//
// Blocking contract: send() and receive() never block and never allocate; wait_readable() blocks
// in poll() for at most its timeout. set_filters() is set-up time only (may allocate, throws).

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhp/hal/can/frame.h"

namespace rhp::hal::can {

class CanError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class SendStatus {
  kOk,
  kDropped,  ///< transmit queue full (ENOBUFS/EAGAIN): frame not sent, counted in tx_dropped
  kError,    ///< any other failure (interface down, ...): counted in tx_errors
};

/// Counters, updated with relaxed atomics by the owning thread.
struct BusStats {
  std::atomic<std::uint64_t> tx_frames{0};
  std::atomic<std::uint64_t> tx_dropped{0};  ///< ENOBUFS / EAGAIN on send
  std::atomic<std::uint64_t> tx_errors{0};
  std::atomic<std::uint64_t> rx_frames{0};
  std::atomic<std::uint64_t> rx_error_frames{0};
  std::atomic<std::uint64_t> rx_dropped{
      0};  ///< frames the socket lost (SO_RXQ_OVFL) or peers could not deliver
  std::atomic<std::uint64_t> bus_off_events{0};
  std::atomic<std::uint64_t> error_passive_events{0};
  std::atomic<std::uint64_t> controller_overflow_events{0};
};

class CanBus {
 public:
  virtual ~CanBus() = default;
  CanBus() = default;
  CanBus(const CanBus&) = delete;
  CanBus& operator=(const CanBus&) = delete;

  /// Queues one frame for transmission. Never blocks.
  [[nodiscard]] virtual SendStatus send(const CanFrame& frame) noexcept = 0;
  /// Takes one received frame if there is one (data frame passing the filters, or an error
  /// frame). Never blocks. Error frames are decoded into the bus-off/passive/overflow counters
  /// before they are returned.
  [[nodiscard]] virtual bool receive(CanFrame& out) noexcept = 0;
  /// Waits up to `timeout_ms` (>= 0) for a frame to be readable. Returns true if one is.
  [[nodiscard]] virtual bool wait_readable(int timeout_ms) noexcept = 0;
  /// Replaces the receive filters (empty = receive every data frame). Set-up time only.
  virtual void set_filters(const std::vector<CanFilter>& filters) = 0;
  /// Interface name as given, e.g. "vcan0" or "loop:vcan0".
  [[nodiscard]] virtual const std::string& name() const = 0;
  /// True for the in-host loopback bus, false for SocketCAN.
  [[nodiscard]] virtual bool is_loopback() const = 0;

  /// Counters of this bus (a decorator returns those of the bus it wraps).
  [[nodiscard]] virtual const BusStats& stats() const { return stats_; }

 protected:
  /// Updates the error counters from an error frame; transports call this on receive.
  void count_error_frame(const CanFrame& frame) noexcept;
  BusStats stats_;
};

/// How open_bus picks a transport.
enum class BusSelection {
  kAuto,         ///< "loop:<name>" -> loopback; else SocketCAN if the interface exists, else
                 ///< loopback "loop:<name>" with a log line saying so
  kRequireReal,  ///< SocketCAN or throw (the vcan tests use this: they must not fall back)
};

/// Opens a bus on `iface` ("can0", "vcan0", or "loop:<name>"). Throws CanError when the bus
/// cannot be opened. `log` receives one line when the loopback fallback is taken (stderr if
/// empty).
std::unique_ptr<CanBus> open_bus(const std::string& iface,
                                 BusSelection selection = BusSelection::kAuto,
                                 const std::function<void(const std::string&)>& log = {});

/// True if a network interface of that name exists on this host.
[[nodiscard]] bool interface_exists(const std::string& iface);

}  // namespace rhp::hal::can
