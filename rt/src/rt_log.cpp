#include "rhp/rt/rt_log.h"

#include <chrono>
#include <cstring>

namespace rhp::rt {

const char* to_string(LogLevel level) noexcept {
  switch (level) {
    case LogLevel::kDebug:
      return "debug";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarn:
      return "warn";
    case LogLevel::kError:
      return "error";
  }
  return "?";
}

std::size_t format_log_line(const LogRecord& record, char* out, std::size_t out_size) noexcept {
  if (out_size == 0) {
    return 0;
  }
  std::size_t len = 0;
  std::size_t arg = 0;
  const char* f = record.format ? record.format : "";
  while (*f != '\0' && len + 1 < out_size) {
    if (f[0] == '{' && f[1] == '}' && arg < record.arg_count) {
      const int n = std::snprintf(out + len, out_size - len, "%g", record.args[arg++]);
      if (n > 0) {
        len += static_cast<std::size_t>(n);
        if (len >= out_size) {
          len = out_size - 1;
        }
      }
      f += 2;
    } else {
      out[len++] = *f++;
    }
  }
  out[len] = '\0';
  return len;
}

RtLog::RtLog(Sinks sinks, const lockfree::Clock& clock)
    : sinks_(sinks),
      clock_(clock),
      lines_(std::make_unique<lockfree::SpscQueue<LogRecord, kLineCapacity>>()) {}

RtLog::~RtLog() {
  stop();
}

void RtLog::start(int poll_ms) {
  if (running_.exchange(true)) {
    return;
  }
  writer_ = std::thread([this, poll_ms] {
    while (running_.load(std::memory_order_acquire)) {
      if (drain() == 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
      }
    }
  });
}

void RtLog::stop() {
  if (running_.exchange(false) && writer_.joinable()) {
    writer_.join();
  }
  drain();
}

bool RtLog::log(LogLevel level, const char* format, std::initializer_list<double> args) noexcept {
  if (level < sinks_.min_level) {
    return true;
  }
  LogRecord record;
  record.stamp_ns = clock_.now_ns();
  record.format = format;
  record.level = level;
  for (double a : args) {
    if (record.arg_count == record.args.size()) {
      break;
    }
    record.args[record.arg_count++] = a;
  }
  return lines_->try_push(record);  // a full queue counts the drop itself
}

void RtLog::write_header(std::int64_t stamp_ns) {
  header_written_ = true;
  if (sinks_.text == nullptr) {
    return;
  }
  // Measured against the system's monotonic clock: exact for MonotonicClock, meaningless (and
  // said so) for a virtual clock that does not follow it.
  const std::int64_t offset = lockfree::wall_minus_monotonic_ns();
  const std::int64_t skew = clock_.now_ns() - lockfree::monotonic_now_ns();
  const bool follows_monotonic = skew > -lockfree::kNsPerSecond && skew < lockfree::kNsPerSecond;
  std::fprintf(sinks_.text,
               "[%lld.%06lld] [rt] [info] time stamps: seconds on the monotonic clock%s; "
               "wall = stamp + %lld.%09lld s\n",
               static_cast<long long>(stamp_ns / lockfree::kNsPerSecond),
               static_cast<long long>((stamp_ns % lockfree::kNsPerSecond) / 1000),
               follows_monotonic ? "" : " (virtual time: the wall offset does not apply)",
               static_cast<long long>(offset / lockfree::kNsPerSecond),
               static_cast<long long>(offset % lockfree::kNsPerSecond));
}

std::size_t RtLog::drain() {
  std::size_t written = 0;
  char buffer[512];
  LogRecord line;
  while (lines_->try_pop(line)) {
    if (!header_written_) {
      write_header(line.stamp_ns);  // the first record's stamp: the log never goes backwards
    }
    if (sinks_.text != nullptr) {
      format_log_line(line, buffer, sizeof(buffer));
      const long long sec = line.stamp_ns / lockfree::kNsPerSecond;
      const long long usec = (line.stamp_ns % lockfree::kNsPerSecond) / 1000;
      std::fprintf(sinks_.text, "[%lld.%06lld] [rt] [%s] %s\n", sec, usec, to_string(line.level),
                   buffer);
    }
    ++written;
    written_lines_.fetch_add(1, std::memory_order_relaxed);
  }
  if (written > 0 && sinks_.text != nullptr) {
    std::fflush(sinks_.text);
  }
  return written;
}

}  // namespace rhp::rt
