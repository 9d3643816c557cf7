#pragma once
// Logging from the real-time thread without blocking it.
//
// The RT thread (the single producer) enqueues fixed-size records: a format string with static
// storage duration plus up to four numeric arguments ("{}" placeholders, formatted by the writer,
// never on the RT thread). A non-RT writer thread drains the queue every few milliseconds and
// writes the lines. When the queue is full the record is dropped and counted; the RT side never
// waits. (CAN frames take the same route through hal::can::LoggedBus / CanLogger, which write the
// can-utils log; this class carries the text lines.)
//
// Time: records are stamped on the injected clock (the process's one time base, see
// rhp/lockfree/clock.h) when log() is called, by the single producer, so a log's stamps never go
// backwards. Lines show that clock in seconds ("[12345.678901]"); the writer's first line states
// the wall-clock offset, measured once, that maps them to wall time.

#include <array>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <initializer_list>
#include <memory>
#include <thread>

#include "rhp/lockfree/clock.h"
#include "rhp/lockfree/spsc_queue.h"

namespace rhp::rt {

enum class LogLevel : std::uint8_t { kDebug, kInfo, kWarn, kError };
[[nodiscard]] const char* to_string(LogLevel level) noexcept;

struct LogRecord {
  std::int64_t stamp_ns = 0;     ///< on the log's clock
  const char* format = nullptr;  ///< static storage duration; "{}" marks an argument
  std::array<double, 4> args{};
  std::uint8_t arg_count = 0;
  LogLevel level = LogLevel::kInfo;
};

/// Substitutes the record's arguments for "{}" in its format (%g style). No allocation.
std::size_t format_log_line(const LogRecord& record, char* out, std::size_t out_size) noexcept;

class RtLog {
 public:
  static constexpr std::size_t kLineCapacity = 1024;

  struct Sinks {
    std::FILE* text = stderr;  ///< log lines; nullptr discards them
    LogLevel min_level = LogLevel::kInfo;
  };

  /// `clock` must outlive the log.
  explicit RtLog(Sinks sinks, const lockfree::Clock& clock = lockfree::monotonic_clock());
  ~RtLog();  ///< stops the writer after a final drain
  RtLog(const RtLog&) = delete;
  RtLog& operator=(const RtLog&) = delete;

  /// Starts the non-RT writer thread (polls every `poll_ms`).
  void start(int poll_ms = 5);
  /// Stops the writer thread and drains what is left. Idempotent.
  void stop();

  // --- RT side: one producer thread only. Wait-free, no allocation. ---
  /// `format` must have static storage duration (a string literal).
  [[nodiscard]] bool log(LogLevel level, const char* format,
                         std::initializer_list<double> args = {}) noexcept;

  [[nodiscard]] std::uint64_t dropped_lines() const noexcept { return lines_->dropped(); }
  [[nodiscard]] std::uint64_t written_lines() const noexcept {
    return written_lines_.load(std::memory_order_relaxed);
  }

  /// Writes everything queued now; returns the number of records written. Consumer side: call it
  /// only when the writer thread is not running (tests), the writer thread calls it otherwise.
  std::size_t drain();

 private:
  void write_header(std::int64_t stamp_ns);

  Sinks sinks_;
  const lockfree::Clock& clock_;
  std::unique_ptr<lockfree::SpscQueue<LogRecord, kLineCapacity>> lines_;
  bool header_written_ = false;  ///< consumer side
  std::atomic<std::uint64_t> written_lines_{0};
  std::atomic<bool> running_{false};
  std::thread writer_;
};

}  // namespace rhp::rt
