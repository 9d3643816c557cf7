#include "rhp/rt/rt_log.h"

#include <chrono>
#include <cstring>

#include "rhp/rt/clock.h"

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

RtLog::RtLog(Sinks sinks)
    : sinks_(sinks), lines_(std::make_unique<SpscQueue<LogRecord, kLineCapacity>>()) {}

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
  record.realtime_ns = realtime_now_ns();
  record.format = format;
  record.level = level;
  for (double a : args) {
    if (record.arg_count == record.args.size()) {
      break;
    }
    record.args[record.arg_count++] = a;
  }
  if (!lines_->try_push(record)) {
    dropped_lines_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  return true;
}

std::size_t RtLog::drain() {
  std::size_t written = 0;
  char buffer[512];
  LogRecord line;
  while (lines_->try_pop(line)) {
    if (sinks_.text != nullptr) {
      format_log_line(line, buffer, sizeof(buffer));
      const long long sec = line.realtime_ns / kNsPerSecond;
      const long long usec = (line.realtime_ns % kNsPerSecond) / 1000;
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
