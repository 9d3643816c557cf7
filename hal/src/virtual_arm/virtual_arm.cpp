#include "rhp/hal/virtual_arm/virtual_arm.h"

#include <linux/can/error.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <sstream>

namespace rhp::hal::virtual_arm {

using namespace rhp::hal::canopen;

namespace {

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

socklen_t control_address(const std::string& name, sockaddr_un& addr) {
  addr = sockaddr_un{};
  addr.sun_family = AF_UNIX;
  const std::string path = "rhp-virtual-arm:" + name;
  const std::size_t n = std::min(path.size(), sizeof(addr.sun_path) - 1);
  std::memcpy(addr.sun_path + 1, path.data(), n);
  return static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + n);
}

std::vector<std::string> split(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> out;
  std::string word;
  while (in >> word) out.push_back(word);
  return out;
}

}  // namespace

VirtualArm::VirtualArm(const CanCellConfig& config, std::unique_ptr<can::CanBus> bus,
                       const std::string& control_name)
    : config_(config), bus_(std::move(bus)) {
  const std::int64_t now = monotonic_ns();
  for (const DriveConfig& d : config_.drives)
    drives_.push_back(std::make_unique<VirtualDrive>(d, now));
  gates_.resize(drives_.size());
  position_count_ = drives_.size();
  positions_ = std::make_unique<std::atomic<double>[]>(position_count_);
  for (std::size_t i = 0; i < position_count_; ++i)
    positions_[i].store(drives_[i]->position(), std::memory_order_relaxed);
  bus_->set_filters({});  // a drive sees the whole bus (NMT, SYNC, its SDO and RPDOs)
  if (!control_name.empty()) {
    control_fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    const socklen_t len = control_address(control_name, addr);
    if (control_fd_ < 0 || bind(control_fd_, reinterpret_cast<sockaddr*>(&addr), len) != 0) {
      const int err = errno;
      if (control_fd_ >= 0) close(control_fd_);
      throw can::CanError("virtual arm control channel '" + control_name +
                          "': " + std::strerror(err));
    }
  }
}

VirtualArm::~VirtualArm() {
  if (control_fd_ >= 0) close(control_fd_);
}

std::vector<double> VirtualArm::positions() const {
  std::vector<double> out(position_count_);
  for (std::size_t i = 0; i < position_count_; ++i)
    out[i] = positions_[i].load(std::memory_order_relaxed);
  return out;
}

void VirtualArm::schedule(int at_ms, const std::string& command) {
  schedule_.emplace_back(at_ms, command);
  std::stable_sort(schedule_.begin(), schedule_.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
}

std::vector<VirtualDrive*> VirtualArm::select(const std::string& node, std::string& error) {
  std::vector<VirtualDrive*> out;
  for (auto& d : drives_) {
    if (node == "all" || node == std::to_string(d->node()) || node == d->name())
      out.push_back(d.get());
  }
  if (out.empty()) error = "error: no drive '" + node + "' (node id, drive name or 'all')";
  return out;
}

std::string VirtualArm::apply(const std::string& command, std::int64_t now_ns) {
  const std::vector<std::string> w = split(command);
  if (w.empty()) return "error: empty command";
  const std::string& verb = w[0];
  std::vector<CanFrame> out;
  if (verb == "status") {
    std::ostringstream s;
    s << "ok";
    for (std::size_t i = 0; i < drives_.size(); ++i) {
      const VirtualDrive& d = *drives_[i];
      s << "\nnode " << int{d.node()} << " " << d.name() << ": nmt " << to_string(d.nmt())
        << ", 402 " << to_string(d.state()) << ", position " << std::lround(d.position())
        << ", velocity " << std::lround(d.velocity()) << ", target " << d.target()
        << (d.heartbeat_stopped() ? ", heartbeat stopped" : "")
        << (d.master_lost() ? ", master heartbeat lost" : "")
        << (d.sdo_silent() ? ", sdo silent" : "") << (gates_[i].drop > 0 ? ", dropping" : "")
        << (gates_[i].delay_ms > 0 ? ", delaying" : "");
    }
    if (bus_silent_) s << "\nbus silent";
    return s.str();
  }
  if (verb == "bus-silent" || verb == "bus-resume") {
    bus_silent_ = verb == "bus-silent";
    return "ok";
  }
  if (verb == "bus-off" || verb == "bus-restart") {
    CanFrame f;
    f.error = true;
    f.id = verb == "bus-off" ? CAN_ERR_BUSOFF : CAN_ERR_RESTARTED;
    f.len = 8;
    bus_off_injected_ = verb == "bus-off";
    out.push_back(f);
    emit(out, now_ns);
    return "ok";
  }
  if (verb == "error-flood") {
    // N controller error frames (error passive, rx overflow) in one burst, optionally with a
    // bus-off as the last one.
    int count = 0;
    try {
      count = w.size() > 1 ? std::stoi(w[1]) : 0;
    } catch (const std::exception&) {
      count = 0;
    }
    if (count < 1 || count > 10'000) return "error: error-flood N [bus-off], N in [1, 10000]";
    const bool with_bus_off = w.size() > 2 && w[2] == "bus-off";
    CanFrame f;
    f.error = true;
    f.id = CAN_ERR_CRTL;
    f.len = 8;
    f.data[1] = CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_RX_OVERFLOW;
    f.data[7] = 130;
    for (int i = 0; i < count; ++i) {
      if (with_bus_off && i == count - 1) {
        f = CanFrame{};
        f.error = true;
        f.id = CAN_ERR_BUSOFF;
        f.len = 8;
        bus_off_injected_ = true;
      }
      out.push_back(f);
      emit(out, now_ns);
    }
    return "ok";
  }
  if (verb == "clear") {
    if (bus_off_injected_) {
      // The controller recovers: a state change back to error active, which is what clears a
      // bus-off on the master's side.
      CanFrame f;
      f.error = true;
      f.id = CAN_ERR_RESTARTED;
      f.len = 8;
      bus_off_injected_ = false;
      out.push_back(f);
      emit(out, now_ns);
    }
    bus_silent_ = false;
    for (auto& g : gates_) g = Gate{};
    delayed_.clear();
    for (auto& d : drives_) {
      d->set_heartbeat_stopped(false);
      d->set_sdo_silent(false);
    }
    return "ok";
  }
  if (w.size() < 2) return "error: '" + verb + "' needs a node id (or 'all')";
  std::string error;
  const std::vector<VirtualDrive*> targets = select(w[1], error);
  if (targets.empty()) return error;
  auto gate_of = [&](VirtualDrive* d) -> Gate& {
    for (std::size_t i = 0; i < drives_.size(); ++i) {
      if (drives_[i].get() == d) return gates_[i];
    }
    return gates_[0];
  };
  try {
    if (verb == "stop-heartbeat" || verb == "resume-heartbeat") {
      for (VirtualDrive* d : targets) d->set_heartbeat_stopped(verb == "stop-heartbeat");
    } else if (verb == "sdo-silent" || verb == "sdo-answer") {
      for (VirtualDrive* d : targets) d->set_sdo_silent(verb == "sdo-silent");
    } else if (verb == "emcy") {
      const auto code =
          static_cast<std::uint16_t>(w.size() > 2 ? std::stoul(w[2], nullptr, 0) : 0x2310);
      for (VirtualDrive* d : targets) d->inject_fault(code, now_ns, out);
    } else if (verb == "drop") {
      if (w.size() < 3) return "error: drop NODE FRACTION";
      const double fraction = std::stod(w[2]);
      if (!(fraction >= 0.0 && fraction <= 1.0)) return "error: drop fraction must be in [0, 1]";
      for (VirtualDrive* d : targets) gate_of(d).drop = fraction;
    } else if (verb == "delay") {
      if (w.size() < 3) return "error: delay NODE MS";
      const int ms = std::stoi(w[2]);
      if (ms < 0 || ms > 10'000) return "error: delay must be in [0, 10000] ms";
      for (VirtualDrive* d : targets) gate_of(d).delay_ms = ms;
    } else if (verb == "reboot") {
      for (VirtualDrive* d : targets) d->reboot(now_ns, out);
    } else if (verb == "warn") {
      // An EMCY that is a warning by CiA 301 (error register without bits 0-5) unless REGISTER
      // says otherwise; the drive's state does not change.
      const auto code =
          static_cast<std::uint16_t>(w.size() > 2 ? std::stoul(w[2], nullptr, 0) : 0x4210);
      const auto reg = static_cast<std::uint8_t>(w.size() > 3 ? std::stoul(w[3], nullptr, 0) : 0);
      for (VirtualDrive* d : targets) d->send_emcy(code, reg, out);
    } else if (verb == "mode-delay") {
      if (w.size() < 3) return "error: mode-delay NODE MS";
      const int ms = std::stoi(w[2]);
      if (ms < 0 || ms > 60'000) return "error: mode-delay must be in [0, 60000] ms";
      for (VirtualDrive* d : targets) d->set_mode_switch_ms(ms);
    } else {
      return "error: unknown command '" + verb + "'";
    }
  } catch (const std::exception&) {
    return "error: bad number in '" + command + "'";
  }
  emit(out, now_ns);
  return "ok";
}

void VirtualArm::emit(std::vector<CanFrame>& frames, std::int64_t now_ns) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (const CanFrame& f : frames) {
    if (bus_silent_) continue;
    int idx = f.error ? -1 : config_.drive_index(node_of(f.id));
    if (idx >= 0) {
      const Gate& g = gates_[static_cast<std::size_t>(idx)];
      if (g.drop > 0.0 && uniform(rng_) < g.drop) continue;
      if (g.delay_ms > 0) {
        delayed_.push_back(Delayed{now_ns + std::int64_t{g.delay_ms} * 1'000'000, f});
        continue;
      }
    }
    (void)bus_->send(f);  // tx queue full: the frame is lost, as on a real controller
  }
  frames.clear();
}

void VirtualArm::serve_control(std::int64_t now_ns) {
  {
    std::lock_guard<std::mutex> lock(exec_mutex_);
    while (!exec_queue_.empty()) {
      auto [command, promise] = exec_queue_.front();
      exec_queue_.pop_front();
      promise->set_value(apply(command, now_ns));
    }
  }
  if (control_fd_ < 0) return;
  for (;;) {
    char buf[512];
    sockaddr_un from{};
    socklen_t from_len = sizeof(from);
    const ssize_t n = recvfrom(control_fd_, buf, sizeof(buf) - 1, MSG_DONTWAIT,
                               reinterpret_cast<sockaddr*>(&from), &from_len);
    if (n < 0) return;
    const std::string reply = apply(std::string(buf, static_cast<std::size_t>(n)), now_ns);
    std::fprintf(stderr, "rhp.virtual-arm: control: %.*s -> %s\n", static_cast<int>(n), buf,
                 reply.c_str());
    (void)sendto(control_fd_, reply.data(), reply.size(), MSG_DONTWAIT,
                 reinterpret_cast<sockaddr*>(&from), from_len);
  }
}

std::string VirtualArm::execute(const std::string& command) {
  if (!running_.load()) {
    std::lock_guard<std::mutex> lock(apply_mutex_);
    return apply(command, monotonic_ns());
  }
  auto promise = std::make_shared<std::promise<std::string>>();
  std::future<std::string> reply = promise->get_future();
  {
    std::lock_guard<std::mutex> lock(exec_mutex_);
    exec_queue_.emplace_back(command, promise);
  }
  if (reply.wait_for(std::chrono::seconds(5)) != std::future_status::ready)
    return "error: virtual arm not responding";
  return reply.get();
}

void VirtualArm::run(const std::atomic<bool>& stop) {
  std::lock_guard<std::mutex> lock(apply_mutex_);
  running_.store(true);
  const std::int64_t start = monotonic_ns();
  std::vector<CanFrame> out;
  out.reserve(64);
  for (auto& d : drives_) d->power_on(start, out);
  emit(out, start);
  CanFrame frame;
  while (!stop.load()) {
    std::int64_t now = monotonic_ns();
    std::int64_t due = now + 5'000'000;  // control channel latency bound
    for (const auto& d : drives_) due = std::min(due, d->next_due_ns());
    if (!delayed_.empty()) due = std::min(due, delayed_.front().due_ns);
    if (next_scheduled_ < schedule_.size())
      due = std::min(due, start + std::int64_t{schedule_[next_scheduled_].first} * 1'000'000);
    const int timeout_ms = due <= now ? 0 : static_cast<int>((due - now + 999'999) / 1'000'000);
    (void)bus_->wait_readable(timeout_ms);
    now = monotonic_ns();
    while (bus_->receive(frame)) {
      for (auto& d : drives_) d->handle(frame, now, out);
      emit(out, now);
    }
    for (auto& d : drives_) d->tick(now, out);
    emit(out, now);
    for (std::size_t i = 0; i < position_count_; ++i)
      positions_[i].store(drives_[i]->position(), std::memory_order_relaxed);
    while (!delayed_.empty() && delayed_.front().due_ns <= now) {
      if (!bus_silent_) (void)bus_->send(delayed_.front().frame);
      delayed_.pop_front();
    }
    while (next_scheduled_ < schedule_.size() &&
           start + std::int64_t{schedule_[next_scheduled_].first} * 1'000'000 <= now) {
      const std::string reply = apply(schedule_[next_scheduled_].second, now);
      std::fprintf(stderr, "rhp.virtual-arm: scheduled at %d ms: %s -> %s\n",
                   schedule_[next_scheduled_].first, schedule_[next_scheduled_].second.c_str(),
                   reply.c_str());
      ++next_scheduled_;
    }
    serve_control(now);
  }
  running_.store(false);
  std::lock_guard<std::mutex> exec_lock(exec_mutex_);
  for (auto& [command, promise] : exec_queue_) promise->set_value("error: virtual arm stopped");
  exec_queue_.clear();
}

std::string send_control_command(const std::string& name, const std::string& command,
                                 int timeout_ms) {
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw can::CanError(std::string("control channel: socket: ") + std::strerror(errno));
  sockaddr_un self{};
  self.sun_family = AF_UNIX;
  // Autobind to a unique abstract address so that the arm can reply.
  if (bind(fd, reinterpret_cast<sockaddr*>(&self), sizeof(sa_family_t)) != 0) {
    close(fd);
    throw can::CanError(std::string("control channel: bind: ") + std::strerror(errno));
  }
  sockaddr_un addr{};
  const socklen_t len = control_address(name, addr);
  if (sendto(fd, command.data(), command.size(), 0, reinterpret_cast<sockaddr*>(&addr), len) < 0) {
    const int err = errno;
    close(fd);
    throw can::CanError("control channel '" + name + "': " + std::strerror(err) +
                        " (is the virtual arm running?)");
  }
  pollfd pfd{fd, POLLIN, 0};
  if (poll(&pfd, 1, timeout_ms) <= 0) {
    close(fd);
    throw can::CanError("control channel '" + name + "': no reply to '" + command + "' within " +
                        std::to_string(timeout_ms) + " ms");
  }
  char buf[4096];
  const ssize_t n = recv(fd, buf, sizeof(buf), 0);
  close(fd);
  if (n < 0) throw can::CanError(std::string("control channel: recv: ") + std::strerror(errno));
  return std::string(buf, static_cast<std::size_t>(n));
}

}  // namespace rhp::hal::virtual_arm
