#pragma once
// Frames from one process to another on the same host, over a Unix stream socket: the virtual
// camera in `rhp virtual-cell` serving the frames it renders, with their stamps, to a consumer
// such as rhpd's perception.
//
// Wire format, per frame (host byte order: both ends run on one machine): a FrameHeader, then
// rows * cols * channels bytes of pixels (8-bit, rows contiguous).
//
// FrameServer: publish() never blocks the producer. Each client has a one-frame mailbox and its
// own sender thread; a frame published while the previous one is still unsent replaces it, and
// the replaced frame counts as dropped for that client (added to Frame::dropped, the sequence
// keeps its gap). A client that disconnects is forgotten.
//
// SocketFrameSource: a FrameSource that reads them. Its timeout is measured on CLOCK_MONOTONIC
// (the socket's poll), not on an injected clock; the frames' stamps are the server's.

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "rhp/hal/camera/frame.h"
#include "rhp/hal/camera/frame_source.h"

namespace rhp::hal::camera {

struct FrameHeader {
  static constexpr std::uint32_t kMagic = 0x52465231;  // "RFR1"
  std::uint32_t magic = kMagic;
  std::uint32_t rows = 0;
  std::uint32_t cols = 0;
  std::uint32_t channels = 0;
  std::int64_t capture_ns = 0;
  std::uint64_t sequence = 0;
  std::uint64_t dropped = 0;
};

class FrameServer {
 public:
  /// Listens on `socket_path` (an existing socket file there is replaced). Throws CameraError
  /// naming the path if it cannot bind.
  explicit FrameServer(std::string socket_path);
  ~FrameServer();
  FrameServer(const FrameServer&) = delete;
  FrameServer& operator=(const FrameServer&) = delete;

  /// Hands `frame` (8-bit, 1 or 3 channels) to every connected client; never blocks on them.
  void publish(const Frame& frame);
  [[nodiscard]] std::size_t clients() const;
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  struct Client;
  void accept_loop();

  std::string path_;
  int listen_fd_ = -1;
  int wake_pipe_[2] = {-1, -1};
  std::atomic<bool> stopping_{false};
  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<Client>> clients_;
  std::thread acceptor_;
};

class SocketFrameSource final : public FrameSource {
 public:
  /// Connects to a FrameServer. Throws CameraError naming the path if nothing listens there.
  explicit SocketFrameSource(std::string socket_path);
  ~SocketFrameSource() override;
  SocketFrameSource(const SocketFrameSource&) = delete;
  SocketFrameSource& operator=(const SocketFrameSource&) = delete;

  /// kEnd once the server closed the connection; kError on a malformed frame.
  [[nodiscard]] FrameResult next(std::int64_t timeout_ns) override;
  [[nodiscard]] std::string describe() const override { return "socket:" + path_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::optional<FrameStatus> finished_;
  std::string error_;
};

}  // namespace rhp::hal::camera
