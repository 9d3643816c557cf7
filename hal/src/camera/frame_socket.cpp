#include "rhp/hal/camera/frame_socket.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <optional>

namespace rhp::hal::camera {
namespace {

constexpr std::uint32_t kMaxSide = 16384;

sockaddr_un address_of(const std::string& path) {
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof(address.sun_path)) {
    throw CameraError("frame socket '" + path + "': path empty or longer than " +
                      std::to_string(sizeof(address.sun_path) - 1) + " bytes");
  }
  std::memcpy(address.sun_path, path.c_str(), path.size() + 1);
  return address;
}

bool write_all(int fd, const void* data, std::size_t size) {
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  while (size > 0) {
    const ssize_t n = ::send(fd, bytes, size, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    bytes += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

/// Reads exactly `size` bytes: 1 done, 0 the peer closed before the first byte, -1 error or a
/// close mid-way.
int read_all(int fd, void* data, std::size_t size) {
  auto* bytes = static_cast<std::uint8_t*>(data);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::recv(fd, bytes + done, size - done, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n == 0) return done == 0 ? 0 : -1;
    if (n < 0) return -1;
    done += static_cast<std::size_t>(n);
  }
  return 1;
}

}  // namespace

struct FrameServer::Client {
  int fd = -1;
  std::mutex mutex;
  std::condition_variable wake;
  std::optional<std::pair<FrameHeader, std::vector<std::uint8_t>>> pending;
  std::uint64_t replaced = 0;  ///< frames dropped by this client's mailbox so far
  bool stop = false;
  std::atomic<bool> alive{true};
  std::thread sender;

  void send_loop() {
    for (;;) {
      std::pair<FrameHeader, std::vector<std::uint8_t>> item;
      {
        std::unique_lock<std::mutex> lock(mutex);
        wake.wait(lock, [this] { return stop || pending.has_value(); });
        if (stop) break;
        item = std::move(*pending);
        pending.reset();
      }
      if (!write_all(fd, &item.first, sizeof(item.first)) ||
          !write_all(fd, item.second.data(), item.second.size())) {
        break;
      }
    }
    alive.store(false);
  }
};

FrameServer::FrameServer(std::string socket_path) : path_(std::move(socket_path)) {
  const sockaddr_un address = address_of(path_);
  listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0)
    throw CameraError("frame socket: socket(): " + std::string(std::strerror(errno)));
  ::unlink(path_.c_str());
  if (::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0 ||
      ::listen(listen_fd_, 8) != 0) {
    const std::string reason = std::strerror(errno);
    ::close(listen_fd_);
    throw CameraError("frame socket '" + path_ + "': cannot listen: " + reason);
  }
  if (::pipe2(wake_pipe_, O_CLOEXEC) != 0) {
    const std::string reason = std::strerror(errno);
    ::close(listen_fd_);
    throw CameraError("frame socket '" + path_ + "': pipe(): " + reason);
  }
  acceptor_ = std::thread([this] { accept_loop(); });
}

FrameServer::~FrameServer() {
  stopping_.store(true);
  const char byte = 1;
  (void)!::write(wake_pipe_[1], &byte, 1);
  acceptor_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& client : clients_) {
    {
      std::lock_guard<std::mutex> client_lock(client->mutex);
      client->stop = true;
    }
    client->wake.notify_all();
    ::shutdown(client->fd, SHUT_RDWR);  // unblocks a sender stuck in send()
    client->sender.join();
    ::close(client->fd);
  }
  ::close(listen_fd_);
  ::close(wake_pipe_[0]);
  ::close(wake_pipe_[1]);
  ::unlink(path_.c_str());
}

void FrameServer::accept_loop() {
  while (!stopping_.load()) {
    pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {wake_pipe_[0], POLLIN, 0}};
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      return;
    }
    if (fds[1].revents != 0) return;
    if ((fds[0].revents & POLLIN) == 0) continue;
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) continue;
    auto client = std::make_shared<Client>();
    client->fd = fd;
    client->sender = std::thread([raw = client.get()] { raw->send_loop(); });
    std::lock_guard<std::mutex> lock(mutex_);
    clients_.push_back(std::move(client));
  }
}

void FrameServer::publish(const Frame& frame) {
  const cv::Mat image = frame.image.isContinuous() ? frame.image : frame.image.clone();
  FrameHeader header;
  header.rows = static_cast<std::uint32_t>(image.rows);
  header.cols = static_cast<std::uint32_t>(image.cols);
  header.channels = static_cast<std::uint32_t>(image.channels());
  header.capture_ns = frame.capture_ns;
  header.sequence = frame.sequence;
  const std::size_t bytes = image.total() * image.elemSize();
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = clients_.begin(); it != clients_.end();) {
    if (!(*it)->alive.load()) {
      (*it)->sender.join();
      ::close((*it)->fd);
      it = clients_.erase(it);
      continue;
    }
    Client& client = **it;
    {
      std::lock_guard<std::mutex> client_lock(client.mutex);
      if (client.pending) ++client.replaced;
      header.dropped = frame.dropped + client.replaced;
      client.pending.emplace(header, std::vector<std::uint8_t>(image.data, image.data + bytes));
    }
    client.wake.notify_one();
    ++it;
  }
}

std::size_t FrameServer::clients() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::size_t alive = 0;
  for (const auto& client : clients_) alive += client->alive.load() ? 1 : 0;
  return alive;
}

SocketFrameSource::SocketFrameSource(std::string socket_path) : path_(std::move(socket_path)) {
  const sockaddr_un address = address_of(path_);
  fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw CameraError("frame socket: socket(): " + std::string(std::strerror(errno)));
  if (::connect(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    const std::string reason = std::strerror(errno);
    ::close(fd_);
    throw CameraError("frame socket '" + path_ + "': no frame server there (" + reason + ")");
  }
}

SocketFrameSource::~SocketFrameSource() {
  ::close(fd_);
}

FrameResult SocketFrameSource::next(std::int64_t timeout_ns) {
  FrameResult result;
  if (finished_) {
    result.status = *finished_;
    result.error = error_;
    return result;
  }
  pollfd fds{fd_, POLLIN, 0};
  const int timeout_ms =
      static_cast<int>(std::max<std::int64_t>((timeout_ns + 999'999) / 1'000'000, 0));
  const int ready = ::poll(&fds, 1, timeout_ms);
  if (ready == 0 || (ready < 0 && errno == EINTR)) {
    result.status = FrameStatus::kTimeout;
    return result;
  }
  const auto fail = [&](FrameStatus status, std::string why) {
    finished_ = status;
    error_ = std::move(why);
    result.status = status;
    result.error = error_;
    return result;
  };
  FrameHeader header;
  const int got = read_all(fd_, &header, sizeof(header));
  if (got == 0) return fail(FrameStatus::kEnd, "");
  if (got < 0) return fail(FrameStatus::kError, "frame socket '" + path_ + "': connection broke");
  if (header.magic != FrameHeader::kMagic || header.rows == 0 || header.cols == 0 ||
      header.rows > kMaxSide || header.cols > kMaxSide ||
      (header.channels != 1 && header.channels != 3)) {
    return fail(FrameStatus::kError, "frame socket '" + path_ + "': malformed frame header");
  }
  cv::Mat image(static_cast<int>(header.rows), static_cast<int>(header.cols),
                header.channels == 3 ? CV_8UC3 : CV_8UC1);
  if (read_all(fd_, image.data, image.total() * image.elemSize()) != 1) {
    return fail(FrameStatus::kError, "frame socket '" + path_ + "': connection broke mid-frame");
  }
  result.status = FrameStatus::kFrame;
  result.frame.image = image;
  result.frame.capture_ns = header.capture_ns;
  result.frame.sequence = header.sequence;
  result.frame.dropped = header.dropped;
  return result;
}

}  // namespace rhp::hal::camera
