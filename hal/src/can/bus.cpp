#include "rhp/hal/can/bus.h"

#include <net/if.h>

#include <iostream>

#include "rhp/hal/can/loopback.h"
#include "rhp/hal/can/socketcan.h"

namespace rhp::hal::can {

void CanBus::count_error_frame(const CanFrame& frame) noexcept {
  stats_.rx_error_frames.fetch_add(1, std::memory_order_relaxed);
  const CanErrorInfo info = decode_error_frame(frame);
  if (info.bus_off) stats_.bus_off_events.fetch_add(1, std::memory_order_relaxed);
  if (info.error_passive) stats_.error_passive_events.fetch_add(1, std::memory_order_relaxed);
  if (info.rx_overflow || info.tx_overflow)
    stats_.controller_overflow_events.fetch_add(1, std::memory_order_relaxed);
}

bool interface_exists(const std::string& iface) {
  return !iface.empty() && iface.size() < IFNAMSIZ && if_nametoindex(iface.c_str()) != 0;
}

std::unique_ptr<CanBus> open_bus(const std::string& iface, BusSelection selection,
                                 const std::function<void(const std::string&)>& log) {
  static const std::string kLoopPrefix = "loop:";
  const bool wants_loop = iface.rfind(kLoopPrefix, 0) == 0;
  if (selection == BusSelection::kRequireReal) {
    if (wants_loop) throw CanError("CAN interface '" + iface + "': a real interface is required");
    return std::make_unique<SocketCanBus>(iface);
  }
  if (wants_loop) return std::make_unique<LoopbackBus>(iface.substr(kLoopPrefix.size()));
  if (interface_exists(iface)) return std::make_unique<SocketCanBus>(iface);
  const std::string line =
      "rhp.can: interface '" + iface +
      "' does not exist on this host; using the in-host loopback bus 'loop:" + iface +
      "' (frames between local processes only, no real CAN)";
  if (log) {
    log(line);
  } else {
    std::cerr << line << "\n";
  }
  return std::make_unique<LoopbackBus>(iface);
}

}  // namespace rhp::hal::can
