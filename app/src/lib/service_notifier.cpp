#include "rhp/app/service_notifier.h"

#include <systemd/sd-daemon.h>

#include <cstdint>
#include <cstdlib>

namespace rhp::app {

ServiceNotifier::ServiceNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  supervised_ = socket != nullptr && socket[0] != '\0';
  std::uint64_t usec = 0;
  // > 0: systemd asked this process (WATCHDOG_PID matches) for keep-alives.
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_ = std::chrono::microseconds(usec);
}

void ServiceNotifier::notify(const std::string& state) {
  if (supervised_) (void)sd_notify(0, state.c_str());
}

void ServiceNotifier::ready(const std::string& status) {
  notify("READY=1\nSTATUS=" + status);
}

void ServiceNotifier::status(const std::string& text) {
  notify("STATUS=" + text);
}

void ServiceNotifier::stopping(const std::string& status) {
  notify("STOPPING=1\nSTATUS=" + status);
}

void ServiceNotifier::keep_alive() {
  if (watchdog_enabled()) notify("WATCHDOG=1");
}

}  // namespace rhp::app
