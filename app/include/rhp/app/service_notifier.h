#pragma once
// The daemon's side of systemd's service protocol (libsystemd, sd_notify(3)): readiness
// (Type=notify), status text, stopping, and the watchdog keep-alive (WatchdogSec=). Outside
// systemd (no NOTIFY_SOCKET) every call is a no-op and the watchdog is off, so the same binary
// runs by hand and under the unit file.

#include <chrono>
#include <string>

namespace rhp::app {

class ServiceNotifier {
 public:
  ServiceNotifier();

  /// READY=1 with a status line.
  void ready(const std::string& status);
  /// STATUS=<text>.
  void status(const std::string& text);
  /// STOPPING=1 with a status line.
  void stopping(const std::string& status);
  /// WATCHDOG=1. Call only while the daemon is healthy: a missing keep-alive is how systemd
  /// learns that it is not.
  void keep_alive();

  /// Whether systemd supervises this process with a watchdog.
  [[nodiscard]] bool watchdog_enabled() const { return watchdog_.count() > 0; }
  /// systemd's watchdog timeout (0 when off); keep-alives go out at half of it.
  [[nodiscard]] std::chrono::microseconds watchdog_timeout() const { return watchdog_; }
  /// Whether a notification socket exists (started by systemd with Type=notify).
  [[nodiscard]] bool supervised() const { return supervised_; }

 private:
  void notify(const std::string& state);

  std::chrono::microseconds watchdog_{0};
  bool supervised_ = false;
};

}  // namespace rhp::app
