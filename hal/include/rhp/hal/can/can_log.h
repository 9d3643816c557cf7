#pragma once
// CAN traffic logs in the can-utils format (candump -l/-L, canplayer -I), one frame a line:
//
//   (1700000000.123456) vcan0 181#0102030405060708
//
// Timestamp: CLOCK_REALTIME seconds with exactly 6 decimals. Identifier: 3 hex digits for a
// standard frame, 8 for an extended or error frame (error frames carry CAN_ERR_FLAG 0x20000000
// in the identifier, as candump writes them). Data: 0..8 bytes as hex pairs; a remote frame is
// "<id>#R" (optionally followed by its length digit). Frames of the loopback bus "loop:X" are
// logged under interface name "X", so a log recorded on a host without CAN replays on a real X.
//
// Real-time contract: LoggedBus pushes every frame it sends or receives into a fixed-size SPSC
// ring (no allocation, no lock, no system call except clock_gettime); CanLogger's own writer
// thread formats and writes the file. A full ring drops the record and counts it.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/can/spsc_ring.h"

namespace rhp::hal::can {

/// A log file line that is not in the can-utils format; what() starts with "<source>:<line>:".
class CanLogError : public std::runtime_error {
 public:
  CanLogError(const std::string& source, std::size_t line, const std::string& what);
  [[nodiscard]] std::size_t line() const { return line_; }

 private:
  std::size_t line_;
};

struct CanLogEntry {
  std::int64_t timestamp_ns = 0;  ///< CLOCK_REALTIME, µs resolution
  std::string iface;
  CanFrame frame;
};

/// Writes one log line (without newline) into `out` (at least kMaxLogLine bytes). Returns its
/// length. No allocation.
inline constexpr std::size_t kMaxLogLine = 96;
std::size_t format_log_line(const CanFrame& frame, std::string_view iface, char* out) noexcept;
/// Convenience for tests and tools.
std::string format_log_line(const CanFrame& frame, std::string_view iface);

/// Parses one line. Throws CanLogError(source, line_number, reason).
CanLogEntry parse_log_line(std::string_view line, std::size_t line_number,
                           const std::string& source = "<log>");
/// Reads a whole log; blank lines are skipped, any other malformed line throws with its number.
std::vector<CanLogEntry> read_log_file(const std::string& path);

/// Writer of a can-utils log fed by per-thread rings.
class CanLogger {
 public:
  static constexpr std::size_t kRingCapacity = 8192;

  /// One producer's ring. Exactly one thread pushes into a channel.
  class Channel {
   public:
    /// Queues `frame` (its timestamp must be set). Never blocks; false if the ring is full.
    bool push(const CanFrame& frame) noexcept { return ring_.try_push(frame); }
    [[nodiscard]] std::size_t dropped() const noexcept { return ring_.dropped(); }

   private:
    friend class CanLogger;
    explicit Channel(std::string iface) : iface_(std::move(iface)) {}
    std::string iface_;
    SpscRing<CanFrame, kRingCapacity> ring_;
  };

  /// Opens (truncates) `path` and starts the writer thread. Throws CanError if it cannot.
  explicit CanLogger(const std::string& path, int flush_period_ms = 20);
  /// Writes out everything queued, then stops the writer thread.
  ~CanLogger();
  CanLogger(const CanLogger&) = delete;
  CanLogger& operator=(const CanLogger&) = delete;

  /// Adds a producer channel for interface name `iface` ("loop:" prefix is stripped). Set-up
  /// time only (allocates); the channel lives as long as the logger.
  Channel& add_channel(const std::string& iface);
  /// Blocks until every record pushed before the call is written and flushed.
  void flush();

  [[nodiscard]] std::uint64_t lines_written() const { return lines_written_.load(); }
  /// Records lost in full rings, over all channels.
  [[nodiscard]] std::uint64_t dropped() const;
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  void run();
  void drain();

  std::string path_;
  std::FILE* file_ = nullptr;
  int flush_period_ms_;
  std::mutex mutex_;  ///< guards channels_ (set-up) and the stop/flush handshake, never the rings
  std::condition_variable wake_;
  std::condition_variable flushed_;
  std::deque<std::unique_ptr<Channel>> channels_;
  std::uint64_t flush_requests_ = 0;
  std::uint64_t flush_done_ = 0;
  bool stop_ = false;
  std::atomic<std::uint64_t> lines_written_{0};
  std::vector<std::pair<CanFrame, const Channel*>> batch_;
  std::thread writer_;
};

/// A bus that logs every frame it sends (stamped with the send time) and receives into a
/// CanLogger channel, then behaves exactly like the bus it wraps.
class LoggedBus final : public CanBus {
 public:
  LoggedBus(std::unique_ptr<CanBus> inner, CanLogger& logger);

  [[nodiscard]] SendStatus send(const CanFrame& frame) noexcept override;
  [[nodiscard]] bool receive(CanFrame& out) noexcept override;
  [[nodiscard]] bool wait_readable(int timeout_ms) noexcept override {
    return inner_->wait_readable(timeout_ms);
  }
  void set_filters(const std::vector<CanFilter>& filters) override { inner_->set_filters(filters); }
  [[nodiscard]] const std::string& name() const override { return inner_->name(); }
  [[nodiscard]] bool is_loopback() const override { return inner_->is_loopback(); }
  [[nodiscard]] const BusStats& stats() const override { return inner_->stats(); }

 private:
  std::unique_ptr<CanBus> inner_;
  CanLogger::Channel& channel_;
};

}  // namespace rhp::hal::can
