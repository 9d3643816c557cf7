#include "rhp/hal/can/loopback.h"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstring>
#include <ctime>

#include "rhp/lockfree/clock.h"

namespace rhp::hal::can {
namespace {

/// One frame on the wire between participants.
struct WireFrame {
  std::uint32_t id;
  std::uint8_t len;
  std::uint8_t flags;  ///< bit0 extended, bit1 rtr, bit2 error
  std::uint8_t reserved[2];
  std::uint8_t data[8];
};
static_assert(sizeof(WireFrame) == 16);

constexpr std::uint8_t kFlagExtended = 1;
constexpr std::uint8_t kFlagRtr = 2;
constexpr std::uint8_t kFlagError = 4;

socklen_t make_address(const std::string& bus, int slot, sockaddr_un& addr) {
  addr = sockaddr_un{};
  addr.sun_family = AF_UNIX;
  const std::string name = "rhp-canloop:" + bus + ":" + std::to_string(slot);
  const std::size_t n = std::min(name.size(), sizeof(addr.sun_path) - 1);
  std::memcpy(addr.sun_path + 1, name.data(), n);  // sun_path[0] = 0: abstract namespace
  return static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + n);
}

}  // namespace

LoopbackBus::LoopbackBus(const std::string& bus_name) : name_("loop:" + bus_name) {
  conns_.fill(-1);
  if (bus_name.empty()) throw CanError("loopback CAN bus needs a name (loop:<name>)");
  for (int slot = 0; slot < kMaxParticipants && slot_ < 0; ++slot) {
    const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0)
      throw CanError("loopback CAN bus '" + bus_name + "': socket: " + std::strerror(errno));
    sockaddr_un addr{};
    const socklen_t len = make_address(bus_name, slot, addr);
    if (bind(fd, reinterpret_cast<sockaddr*>(&addr), len) == 0 &&
        listen(fd, kMaxParticipants) == 0) {
      listen_fd_ = fd;
      slot_ = slot;
    } else {
      close(fd);
    }
  }
  if (slot_ < 0)
    throw CanError("loopback CAN bus '" + bus_name + "' already has " +
                   std::to_string(kMaxParticipants) + " participants");
  for (int slot = 0; slot < kMaxParticipants; ++slot) {
    if (slot == slot_) continue;
    const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) continue;
    sockaddr_un addr{};
    const socklen_t len = make_address(bus_name, slot, addr);
    if (connect(fd, reinterpret_cast<sockaddr*>(&addr), len) == 0) {
      add_connection(fd);
    } else {
      close(fd);  // ECONNREFUSED: nobody on that slot
    }
  }
}

LoopbackBus::~LoopbackBus() {
  for (int& fd : conns_) {
    if (fd >= 0) close(fd);
  }
  if (listen_fd_ >= 0) close(listen_fd_);
}

void LoopbackBus::add_connection(int fd) noexcept {
  for (int& slot : conns_) {
    if (slot < 0) {
      slot = fd;
      return;
    }
  }
  close(fd);
}

void LoopbackBus::drop_connection(std::size_t index) noexcept {
  close(conns_[index]);
  conns_[index] = -1;
}

void LoopbackBus::accept_pending() noexcept {
  for (;;) {
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    add_connection(fd);
  }
}

void LoopbackBus::set_filters(const std::vector<CanFilter>& filters) {
  if (filters.size() > filters_.size())
    throw CanError(name_ + ": at most " + std::to_string(filters_.size()) + " filters");
  filter_count_ = filters.size();
  std::copy(filters.begin(), filters.end(), filters_.begin());
}

SendStatus LoopbackBus::send(const CanFrame& frame) noexcept {
  accept_pending();
  WireFrame wire{};
  wire.id = frame.id;
  wire.len = frame.len > 8 ? 8 : frame.len;
  wire.flags =
      static_cast<std::uint8_t>((frame.extended ? kFlagExtended : 0) | (frame.rtr ? kFlagRtr : 0) |
                                (frame.error ? kFlagError : 0));
  std::memcpy(wire.data, frame.data.data(), 8);
  for (std::size_t i = 0; i < conns_.size(); ++i) {
    if (conns_[i] < 0) continue;
    const ssize_t n = ::send(conns_[i], &wire, sizeof(wire), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == static_cast<ssize_t>(sizeof(wire))) continue;
    if (n < 0 && (errno == EAGAIN || errno == ENOBUFS)) {
      stats_.tx_dropped.fetch_add(1, std::memory_order_relaxed);
    } else {
      drop_connection(i);  // peer gone (EPIPE, ECONNRESET)
    }
  }
  stats_.tx_frames.fetch_add(1, std::memory_order_relaxed);
  return SendStatus::kOk;
}

bool LoopbackBus::receive(CanFrame& out) noexcept {
  accept_pending();
  for (std::size_t k = 0; k < conns_.size(); ++k) {
    const std::size_t i = (next_read_ + k) % conns_.size();
    while (conns_[i] >= 0) {
      WireFrame wire{};
      const ssize_t n = recv(conns_[i], &wire, sizeof(wire), MSG_DONTWAIT);
      if (n < 0 && (errno == EAGAIN || errno == EINTR)) break;
      if (n != static_cast<ssize_t>(sizeof(wire))) {
        drop_connection(i);  // EOF or error: the peer left
        break;
      }
      out = CanFrame{};
      out.id = wire.id;
      out.len = wire.len > 8 ? 8 : wire.len;
      out.extended = (wire.flags & kFlagExtended) != 0;
      out.rtr = (wire.flags & kFlagRtr) != 0;
      out.error = (wire.flags & kFlagError) != 0;
      std::memcpy(out.data.data(), wire.data, 8);
      out.timestamp_ns = lockfree::monotonic_now_ns();
      if (out.error) {
        count_error_frame(out);
      } else {
        bool pass = filter_count_ == 0;
        for (std::size_t f = 0; f < filter_count_ && !pass; ++f) pass = matches(filters_[f], out);
        if (!pass) continue;
        stats_.rx_frames.fetch_add(1, std::memory_order_relaxed);
      }
      next_read_ = (i + 1) % conns_.size();
      return true;
    }
  }
  return false;
}

bool LoopbackBus::wait_readable(int timeout_ms) noexcept {
  std::array<pollfd, kMaxParticipants + 1> fds{};
  nfds_t count = 0;
  fds[count++] = pollfd{listen_fd_, POLLIN, 0};
  for (const int fd : conns_) {
    if (fd >= 0) fds[count++] = pollfd{fd, POLLIN, 0};
  }
  if (poll(fds.data(), count, timeout_ms < 0 ? 0 : timeout_ms) <= 0) return false;
  for (nfds_t i = 1; i < count; ++i) {
    if ((fds[i].revents & (POLLIN | POLLHUP | POLLERR)) != 0) return true;
  }
  // Only a new peer connecting: accept it; the caller polls again.
  accept_pending();
  return false;
}

}  // namespace rhp::hal::can
