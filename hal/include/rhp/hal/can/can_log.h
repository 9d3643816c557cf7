#pragma once
// CAN traffic logs in the can-utils format (candump -l/-L, canplayer -I), one frame a line:
//
//   (1700000000.123456) vcan0 181#0102030405060708
//
// Timestamp: seconds with exactly 6 decimals, on the logger's clock shifted to wall time (see
// "Time" below). Identifier: 3 hex digits for a
// standard frame, 8 for an extended or error frame (error frames carry CAN_ERR_FLAG 0x20000000
// in the identifier, as candump writes them). Data: 0..8 bytes as hex pairs; a remote frame is
// "<id>#R" (optionally followed by its length digit). Frames of the loopback bus "loop:X" are
// logged under interface name "X", so a log recorded on a host without CAN replays on a real X.
// This writer's lines are a subset of what candump writes; can_log_record.h reads all of it
// (CAN FD, `-x` direction marks, drop notes, several interfaces).
//
// Real-time contract: LoggedBus pushes every frame it sends or receives into its channel's
// fixed-size SPSC queue (no allocation, no lock, no system call: a clock read and a few atomic
// operations); CanLogger's own writer thread formats and writes the file. A full queue drops the
// record and counts it.
//
// Time. One clock (injected; the process's time base, rhp/lockfree/clock.h) stamps every record,
// sent or received, at the moment its producer hands it to the log. The can-utils format wants
// wall time, so the logger measures wall - monotonic once when it opens the file, writes
// stamp + that offset, and records the offset beside the log in "<path>.time" (the can-utils
// tools accept no comment lines, so it cannot go into the log itself). The log's stamps are
// therefore never moved by a wall-clock step.
//
// Order. Stamps in one log never decrease, across all channels (threads):
//  - per channel: one producer thread stamps on a monotonic clock at push time, so its queue is
//    in stamp order (the transport's own receive stamp is not used: a frame received earlier but
//    read after a send would otherwise go in behind it);
//  - across channels: the writer holds a record back until no channel can still produce an
//    earlier one. Each drain it publishes a horizon T (its clock reading); a producer raises its
//    stamp to at least the horizon it sees and flags itself "in flight" around stamp-and-push.
//    A channel seen idle after T was published can only push stamps >= T from then on; a
//    channel seen in flight can only push stamps >= the last one popped from it. The writer
//    writes, in stamp order, only the records at or below the minimum of those bounds.
//    (seq_cst on the flag and the horizon gives the one total order the argument needs.)

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <fstream>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/can/can_log_record.h"
#include "rhp/lockfree/clock.h"
#include "rhp/lockfree/spsc_queue.h"

namespace rhp::hal::can {

struct CanLogEntry {
  std::int64_t timestamp_ns = 0;  ///< as written in the log (wall-clock based), µs resolution
  std::string iface;
  CanFrame frame;
};

/// Writes one log line (without newline) into `out` (at least kMaxLogLine bytes). Returns its
/// length. No allocation.
inline constexpr std::size_t kMaxLogLine = 96;
std::size_t format_log_line(const CanFrame& frame, std::string_view iface, char* out) noexcept;
/// Convenience for tests and tools.
std::string format_log_line(const CanFrame& frame, std::string_view iface);

/// Parses one line of a classic-CAN log (what the master replays and CanLogger writes). Throws
/// CanLogError(source, line_number, reason), also for a CAN FD line or a drop note: read those
/// with parse_log_record (can_log_record.h).
CanLogEntry parse_log_line(std::string_view line, std::size_t line_number,
                           const std::string& source = "<log>");
/// A classic-CAN log read a line at a time (a long log is never held in memory).
class CanLogReader {
 public:
  /// Throws CanError if `path` cannot be opened.
  explicit CanLogReader(const std::string& path);
  ~CanLogReader();
  CanLogReader(const CanLogReader&) = delete;
  CanLogReader& operator=(const CanLogReader&) = delete;
  /// The next frame; false at the end. Blank lines are skipped; a malformed line throws
  /// CanLogError naming the file and its number, a read error CanError.
  bool next(CanLogEntry& out);
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
  std::unique_ptr<std::ifstream> in_;
  std::size_t line_number_ = 0;
  std::string line_;
};
/// Reads a whole log with CanLogReader.
std::vector<CanLogEntry> read_log_file(const std::string& path);

/// Writer of a can-utils log fed by per-thread channels.
class CanLogger {
 public:
  static constexpr std::size_t kRingCapacity = 8192;

  /// One producer's queue. Exactly one thread pushes into a channel.
  class Channel {
   public:
    /// Stamps `frame` now (on the logger's clock) and queues it. Never blocks; false (counted)
    /// if the queue is full.
    bool push(const CanFrame& frame) noexcept;
    [[nodiscard]] std::size_t dropped() const noexcept {
      return static_cast<std::size_t>(ring_.dropped());
    }

   private:
    friend class CanLogger;
    Channel(std::string iface, const CanLogger& logger)
        : iface_(std::move(iface)), logger_(logger) {}
    std::string iface_;
    const CanLogger& logger_;
    /// True while the producer is between taking a stamp and having pushed the record.
    std::atomic<bool> in_flight_{false};
    lockfree::SpscQueue<CanFrame, kRingCapacity> ring_;
    // Writer thread only.
    std::int64_t last_popped_ns_ = INT64_MIN;
  };

  /// Opens (truncates) `path`, writes "<path>.time" (the wall-clock offset) and starts the
  /// writer thread. `clock` must outlive the logger. Throws CanError if it cannot.
  explicit CanLogger(const std::string& path, int flush_period_ms = 20,
                     const lockfree::Clock& clock = lockfree::monotonic_clock());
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
  /// Wall - monotonic, measured once at construction: log stamp = clock stamp + this.
  [[nodiscard]] std::int64_t wall_offset_ns() const { return wall_offset_ns_; }

 private:
  /// Pops every channel and writes the records no channel can still precede (see "Order").
  /// With `everything`, writes all it holds (producers have stopped). Returns the clock time the
  /// drain published as its horizon.
  std::int64_t drain(bool everything);
  void write_pending(std::int64_t up_to_ns);
  void run();

  std::string path_;
  const lockfree::Clock& clock_;
  std::int64_t wall_offset_ns_ = 0;
  /// The writer's latest horizon: producers stamp no earlier than this.
  alignas(lockfree::kCacheLineBytes) std::atomic<std::int64_t> horizon_ns_{INT64_MIN};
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
  /// Popped, not yet written (writer thread only); kept sorted by stamp, stable per channel.
  std::vector<std::pair<CanFrame, const Channel*>> pending_;
  std::thread writer_;
};

/// A bus that logs every frame it sends (after the send succeeded) and receives (when read) into
/// a CanLogger channel, then behaves exactly like the bus it wraps. One thread uses a bus (see
/// bus.h), so one thread pushes into its channel.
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
