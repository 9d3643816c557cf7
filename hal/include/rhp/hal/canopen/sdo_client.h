#pragma once
// Blocking SDO client (expedited transfers) for set-up and diagnostics. NOT for the real-time
// thread: every call blocks up to the timeout. Uses its own bus object, so it runs beside the
// real-time PDO traffic without sharing a socket with it.

#include <chrono>
#include <cstdint>
#include <string>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/canopen/codec.h"

namespace rhp::hal::canopen {

struct SdoResult {
  bool ok = false;
  std::uint32_t value = 0;       ///< uploaded value (upload only)
  std::uint32_t abort_code = 0;  ///< set when !ok: the server's abort, or kAbortTimeout
  std::string error;             ///< "node 2 0x6060:00: aborted 0x06020000 (object does not ...)"
};

class SdoClient {
 public:
  /// `bus` must outlive the client; the client sets its filters to SDO replies of all nodes.
  SdoClient(can::CanBus& bus, std::chrono::milliseconds timeout);

  /// Expedited download of `size` (1..4) bytes. Blocks up to the timeout.
  SdoResult download(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                     std::uint8_t size);
  /// Expedited upload. Blocks up to the timeout.
  SdoResult upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub);

  [[nodiscard]] can::CanBus& bus() { return bus_; }

 private:
  SdoResult transfer(const CanFrame& request, bool upload);

  can::CanBus& bus_;
  std::chrono::milliseconds timeout_;
};

}  // namespace rhp::hal::canopen
