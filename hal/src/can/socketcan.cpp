#include "rhp/hal/can/socketcan.h"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

#include "rhp/lockfree/clock.h"

namespace rhp::hal::can {
namespace {

std::string errno_text(int err) {
  return std::string(std::strerror(err)) + " (errno " + std::to_string(err) + ")";
}

}  // namespace

SocketCanBus::SocketCanBus(const std::string& iface) : iface_(iface) {
  if (iface.empty() || iface.size() >= IFNAMSIZ)
    throw CanError("CAN interface name '" + iface + "' is empty or too long");
  fd_ = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0)
    throw CanError("CAN interface '" + iface + "': socket(PF_CAN) failed: " + errno_text(errno) +
                   (errno == EAFNOSUPPORT ? " — this kernel has no CAN support" : ""));
  auto fail = [this](const std::string& what) {
    const int err = errno;
    close(fd_);
    fd_ = -1;
    throw CanError("CAN interface '" + iface_ + "': " + what + ": " + errno_text(err));
  };
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, iface.c_str(), IFNAMSIZ - 1);
  if (ioctl(fd_, SIOCGIFINDEX, &ifr) < 0) fail("no such interface");
  const can_err_mask_t err_mask = CAN_ERR_MASK;
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) < 0)
    fail("enabling error frames");
  const int on = 1;
  if (setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on)) < 0) fail("SO_RXQ_OVFL");
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) < 0) fail("bind");
}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) close(fd_);
}

void SocketCanBus::set_filters(const std::vector<CanFilter>& filters) {
  std::vector<can_filter> raw;
  raw.reserve(filters.size());
  for (const CanFilter& f : filters) {
    // Match standard frames only unless the filter id is beyond 11 bits; RTR frames never.
    const bool eff = f.id > CAN_SFF_MASK || f.mask > CAN_SFF_MASK;
    raw.push_back(
        can_filter{(f.id & (eff ? CAN_EFF_MASK : CAN_SFF_MASK)) | (eff ? CAN_EFF_FLAG : 0U),
                   (f.mask & (eff ? CAN_EFF_MASK : CAN_SFF_MASK)) | CAN_EFF_FLAG | CAN_RTR_FLAG});
  }
  const void* data = raw.empty() ? nullptr : raw.data();
  if (raw.empty()) {
    // "Receive everything": one all-pass filter (a zero-length filter list would receive nothing).
    static const can_filter kAll{0, 0};
    data = &kAll;
    if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, data, sizeof(kAll)) < 0)
      throw CanError("CAN interface '" + iface_ + "': CAN_RAW_FILTER: " + errno_text(errno));
    return;
  }
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, data,
                 static_cast<socklen_t>(raw.size() * sizeof(can_filter))) < 0)
    throw CanError("CAN interface '" + iface_ + "': CAN_RAW_FILTER: " + errno_text(errno));
}

SendStatus SocketCanBus::send(const CanFrame& frame) noexcept {
  can_frame raw{};
  raw.can_id =
      frame.extended ? ((frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (frame.id & CAN_SFF_MASK);
  if (frame.rtr) raw.can_id |= CAN_RTR_FLAG;
  if (frame.error) raw.can_id = (frame.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  raw.can_dlc = frame.len > 8 ? 8 : frame.len;
  std::memcpy(raw.data, frame.data.data(), 8);
  const ssize_t n = ::send(fd_, &raw, sizeof(raw), MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof(raw))) {
    stats_.tx_frames.fetch_add(1, std::memory_order_relaxed);
    return SendStatus::kOk;
  }
  if (n < 0 && (errno == ENOBUFS || errno == EAGAIN)) {
    stats_.tx_dropped.fetch_add(1, std::memory_order_relaxed);
    return SendStatus::kDropped;
  }
  stats_.tx_errors.fetch_add(1, std::memory_order_relaxed);
  return SendStatus::kError;
}

bool SocketCanBus::receive(CanFrame& out) noexcept {
  can_frame raw{};
  iovec iov{&raw, sizeof(raw)};
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(std::uint32_t))];
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof(control);
  const ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
  if (n < static_cast<ssize_t>(sizeof(raw))) return false;
  out = CanFrame{};
  out.timestamp_ns = lockfree::monotonic_now_ns();
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SO_RXQ_OVFL) {
      std::uint32_t drops = 0;
      std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
      if (drops != last_drop_count_) {
        stats_.rx_dropped.fetch_add(drops - last_drop_count_, std::memory_order_relaxed);
        last_drop_count_ = drops;
      }
    }
  }
  out.len = raw.can_dlc > 8 ? 8 : raw.can_dlc;
  std::memcpy(out.data.data(), raw.data, 8);
  if ((raw.can_id & CAN_ERR_FLAG) != 0) {
    out.error = true;
    out.id = raw.can_id & CAN_ERR_MASK;
    count_error_frame(out);
  } else {
    out.extended = (raw.can_id & CAN_EFF_FLAG) != 0;
    out.rtr = (raw.can_id & CAN_RTR_FLAG) != 0;
    out.id = raw.can_id & (out.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
    stats_.rx_frames.fetch_add(1, std::memory_order_relaxed);
  }
  return true;
}

bool SocketCanBus::wait_readable(int timeout_ms) noexcept {
  pollfd pfd{fd_, POLLIN, 0};
  return poll(&pfd, 1, timeout_ms < 0 ? 0 : timeout_ms) > 0 && (pfd.revents & POLLIN) != 0;
}

}  // namespace rhp::hal::can
