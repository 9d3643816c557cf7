#pragma once
// Every control cycle's telemetry into a recorded session (docs/session-format.md, the
// telemetry stream, type 1), on the control thread.
//
// Real-time contract: format_cycle_telemetry writes into the caller's buffer with snprintf (no
// allocation, no lock); CycleTelemetryRecorder hands the text to a recorder producer
// (wait-free; a full ring drops the record, and the recorder notes the drop in the session).

#include <atomic>
#include <cstddef>

#include "rhp/recording/session_recorder.h"
#include "rhp/rt/arm_controller.h"
#include "rhp/rt/control_loop.h"

namespace rhp::rt {

/// The largest text format_cycle_telemetry writes, with margin.
inline constexpr std::size_t kCycleTelemetryBytes = 640;

/// Writes the cycle's telemetry record (JSON) into `out`; returns its length, or 0 if it did not
/// fit in `capacity` bytes.
std::size_t format_cycle_telemetry(const CycleContext& context, const ArmSnapshot& snapshot,
                                   char* out, std::size_t capacity) noexcept;

/// A CycleObserver (ArmController::set_cycle_observer, set before the loop starts) that records
/// each cycle while enabled. `producer` is used by the control thread only.
class CycleTelemetryRecorder final : public CycleObserver {
 public:
  explicit CycleTelemetryRecorder(recording::SessionRecorder::Producer& producer)
      : producer_(producer) {}

  void on_cycle_end(const CycleContext& context, const ArmSnapshot& snapshot) noexcept override;

  /// Any thread: whether cycles are recorded from the next one on (default: on).
  void set_enabled(bool enabled) noexcept { enabled_.store(enabled, std::memory_order_relaxed); }

 private:
  recording::SessionRecorder::Producer& producer_;
  std::atomic<bool> enabled_{true};
};

}  // namespace rhp::rt
