#include "rhp/rt/cycle_telemetry.h"

#include <cstdio>
#include <string_view>

namespace rhp::rt {

std::size_t format_cycle_telemetry(const CycleContext& context, const ArmSnapshot& snapshot,
                                   char* out, std::size_t capacity) noexcept {
  const auto& q = snapshot.setpoint;
  const auto& m = snapshot.measured;
  const int n = std::snprintf(
      out, capacity,
      "{\"cycle\":%llu,\"deadline_ns\":%lld,\"wake_ns\":%lld,\"wake_latency_ns\":%lld,"
      "\"skipped_before\":%u,\"master\":\"%s\",\"all_enabled\":%s,\"motion_active\":%s,"
      "\"setpoint\":[%.6f,%.6f,%.6f,%.6f,%.6f],\"measured\":[%.6f,%.6f,%.6f,%.6f,%.6f]}",
      static_cast<unsigned long long>(context.cycle), static_cast<long long>(context.deadline_ns),
      static_cast<long long>(context.wake_ns),
      static_cast<long long>(context.wake_ns - context.deadline_ns), context.skipped_before,
      hal::canopen::to_string(snapshot.master), snapshot.all_enabled ? "true" : "false",
      snapshot.motion_active ? "true" : "false", q[0], q[1], q[2], q[3], q[4], m[0], m[1], m[2],
      m[3], m[4]);
  if (n <= 0 || static_cast<std::size_t>(n) >= capacity) return 0;
  return static_cast<std::size_t>(n);
}

void CycleTelemetryRecorder::on_cycle_end(const CycleContext& context,
                                          const ArmSnapshot& snapshot) noexcept {
  if (!enabled_.load(std::memory_order_relaxed)) return;
  char text[kCycleTelemetryBytes];
  const std::size_t n = format_cycle_telemetry(context, snapshot, text, sizeof text);
  if (n == 0) return;
  (void)producer_.try_record(recording::Stream::kTelemetry, recording::kTelemetryCycleType,
                             std::string_view(text, n));
}

}  // namespace rhp::rt
