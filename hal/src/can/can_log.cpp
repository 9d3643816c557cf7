#include "rhp/hal/can/can_log.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>

namespace rhp::hal::can {
namespace {

constexpr std::uint32_t kErrFlag = 0x20000000U;
constexpr char kHex[] = "0123456789ABCDEF";

std::string strip_loop_prefix(const std::string& iface) {
  return iface.rfind("loop:", 0) == 0 ? iface.substr(5) : iface;
}

}  // namespace

std::size_t format_log_line(const CanFrame& frame, std::string_view iface, char* out) noexcept {
  std::size_t n = 0;
  const std::int64_t ts = frame.timestamp_ns < 0 ? 0 : frame.timestamp_ns;
  const auto sec = static_cast<unsigned long long>(ts / 1'000'000'000);
  const auto usec = static_cast<unsigned long long>((ts % 1'000'000'000) / 1000);
  const int head = std::snprintf(out, kMaxLogLine, "(%llu.%06llu) ", sec, usec);
  n = head > 0 ? static_cast<std::size_t>(head) : 0;
  const std::size_t name_len = std::min<std::size_t>(iface.size(), 16);
  std::memcpy(out + n, iface.data(), name_len);
  n += name_len;
  out[n++] = ' ';
  std::uint32_t id = frame.id;
  int digits = 3;
  if (frame.error) {
    id = (frame.id & 0x1FFFFFFFU) | kErrFlag;
    digits = 8;
  } else if (frame.extended) {
    id &= 0x1FFFFFFFU;
    digits = 8;
  } else {
    id &= 0x7FFU;
  }
  for (int d = digits - 1; d >= 0; --d) out[n++] = kHex[(id >> (4 * d)) & 0xF];
  out[n++] = '#';
  const std::uint8_t len = frame.len > 8 ? 8 : frame.len;
  if (frame.rtr) {
    out[n++] = 'R';
    if (len > 0) out[n++] = static_cast<char>('0' + len);
  } else {
    for (std::uint8_t i = 0; i < len; ++i) {
      out[n++] = kHex[frame.data[i] >> 4];
      out[n++] = kHex[frame.data[i] & 0xF];
    }
  }
  out[n] = '\0';
  return n;
}

std::string format_log_line(const CanFrame& frame, std::string_view iface) {
  char buf[kMaxLogLine];
  const std::size_t n = format_log_line(frame, iface, buf);
  return std::string(buf, n);
}

CanLogEntry parse_log_line(std::string_view line, std::size_t line_number,
                           const std::string& source) {
  const CanLogRecord record = parse_log_record(line, line_number, source);
  CanLogEntry entry;
  if (record.kind == CanLogLineKind::kDropNote) {
    throw CanLogError(source, line_number, "a DROPCOUNT note where a frame is expected");
  }
  if (!to_classic_frame(record, entry.frame)) {
    throw CanLogError(source, line_number, "CAN FD frame where a classic CAN frame is expected");
  }
  entry.timestamp_ns = record.timestamp_ns;
  entry.iface = record.iface;
  return entry;
}

CanLogReader::CanLogReader(const std::string& path)
    : path_(path), in_(std::make_unique<std::ifstream>(path)) {
  if (!*in_) throw CanError("cannot open CAN log '" + path + "'");
}

CanLogReader::~CanLogReader() = default;

bool CanLogReader::next(CanLogEntry& out) {
  while (std::getline(*in_, line_)) {
    ++line_number_;
    if (line_.find_first_not_of(" \t\r") == std::string::npos) continue;
    out = parse_log_line(line_, line_number_, path_);
    return true;
  }
  if (in_->bad())
    throw CanError("CAN log '" + path_ + "': read error after line " +
                   std::to_string(line_number_));
  return false;
}

std::vector<CanLogEntry> read_log_file(const std::string& path) {
  CanLogReader reader(path);
  std::vector<CanLogEntry> out;
  CanLogEntry entry;
  while (reader.next(entry)) out.push_back(std::move(entry));
  return out;
}

bool CanLogger::Channel::push(const CanFrame& frame) noexcept {
  // Order of operations (see "Order" in can_log.h): flag first, then read the horizon, then the
  // clock. seq_cst on the flag store and the horizon load puts both in the single total order
  // with the writer's horizon store and flag load.
  in_flight_.store(true, std::memory_order_seq_cst);
  const std::int64_t horizon = logger_.horizon_ns_.load(std::memory_order_seq_cst);
  CanFrame logged = frame;
  logged.timestamp_ns = std::max(logger_.clock_.now_ns(), horizon);
  const bool queued = ring_.try_push(logged);
  // release: a writer that reads "idle" also sees the record just pushed.
  in_flight_.store(false, std::memory_order_release);
  return queued;
}

CanLogger::CanLogger(const std::string& path, int flush_period_ms, const lockfree::Clock& clock)
    : path_(path),
      clock_(clock),
      wall_offset_ns_(lockfree::wall_minus_monotonic_ns()),
      flush_period_ms_(flush_period_ms < 1 ? 1 : flush_period_ms) {
  const std::string time_path = path + ".time";
  std::FILE* time_file = std::fopen(time_path.c_str(), "w");
  if (time_file == nullptr)
    throw CanError("cannot open '" + time_path + "' for writing: " + std::strerror(errno));
  // Whether the clock follows CLOCK_MONOTONIC (else: virtual time, e.g. a replay).
  const std::int64_t skew = clock_.now_ns() - lockfree::monotonic_now_ns();
  const bool monotonic = skew > -lockfree::kNsPerSecond && skew < lockfree::kNsPerSecond;
  std::fprintf(time_file,
               "# Time base of the CAN log '%s' (can-utils format).\n"
               "# Its stamps are clock_ns + wall_minus_monotonic_ns, in seconds; the offset was\n"
               "# measured once when the log was opened, so the stamps never follow a wall-clock\n"
               "# step and never decrease.\n"
               "clock: %s\n"
               "wall_minus_monotonic_ns: %lld\n",
               path.c_str(), monotonic ? "monotonic" : "virtual",
               static_cast<long long>(wall_offset_ns_));
  const bool time_ok = std::fclose(time_file) == 0;
  if (!time_ok) throw CanError("cannot write '" + time_path + "': " + std::strerror(errno));
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr)
    throw CanError("cannot open CAN log '" + path + "' for writing: " + std::strerror(errno));
  pending_.reserve(4 * kRingCapacity);
  writer_ = std::thread([this] { run(); });
}

CanLogger::~CanLogger() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  writer_.join();
  std::fclose(file_);
}

CanLogger::Channel& CanLogger::add_channel(const std::string& iface) {
  std::lock_guard<std::mutex> lock(mutex_);
  channels_.push_back(std::unique_ptr<Channel>(new Channel(strip_loop_prefix(iface), *this)));
  return *channels_.back();
}

void CanLogger::flush() {
  std::unique_lock<std::mutex> lock(mutex_);
  const std::uint64_t ticket = ++flush_requests_;
  wake_.notify_all();
  flushed_.wait(lock, [&] { return flush_done_ >= ticket || stop_; });
}

std::uint64_t CanLogger::dropped() const {
  std::uint64_t total = 0;
  for (const auto& c : channels_) total += c->dropped();
  return total;
}

std::int64_t CanLogger::drain(bool everything) {
  // Called with mutex_ held (channels_ stable); the queues themselves need no lock.
  const std::int64_t horizon =
      std::max(clock_.now_ns(), horizon_ns_.load(std::memory_order_relaxed));
  horizon_ns_.store(horizon, std::memory_order_seq_cst);
  std::int64_t bound = INT64_MAX;
  const std::size_t first_new = pending_.size();
  for (auto& channel : channels_) {
    // Read the flag after publishing the horizon and before popping (see "Order" in the header).
    const bool in_flight = channel->in_flight_.load(std::memory_order_seq_cst);
    CanFrame frame;
    bool emptied = true;
    for (;;) {
      if (pending_.size() == pending_.capacity()) {
        emptied = false;  // what is left is not seen yet: bound this channel by what was popped
        break;
      }
      if (!channel->ring_.try_pop(frame)) break;
      channel->last_popped_ns_ = frame.timestamp_ns;
      pending_.emplace_back(frame, channel.get());
    }
    // Later records of this channel are stamped >= its last popped stamp (it is in order) and,
    // if it was idle after the horizon was published, >= the horizon.
    const std::int64_t channel_bound = (in_flight || !emptied)
                                           ? channel->last_popped_ns_
                                           : std::max(horizon, channel->last_popped_ns_);
    bound = std::min(bound, channel_bound);
  }
  // Each channel's records are in stamp order; the stable sort merges them (and keeps records
  // held back from earlier drains, which come first, ahead of equal stamps).
  if (pending_.size() > first_new) {
    std::stable_sort(pending_.begin(), pending_.end(), [](const auto& a, const auto& b) {
      return a.first.timestamp_ns < b.first.timestamp_ns;
    });
  }
  write_pending(everything ? INT64_MAX : bound);
  return horizon;
}

void CanLogger::write_pending(std::int64_t up_to_ns) {
  char line[kMaxLogLine + 1];
  std::size_t written = 0;
  for (const auto& [frame, channel] : pending_) {
    if (frame.timestamp_ns > up_to_ns) break;
    CanFrame wall = frame;
    wall.timestamp_ns += wall_offset_ns_;
    const std::size_t n = format_log_line(wall, channel->iface_, line);
    line[n] = '\n';
    std::fwrite(line, 1, n + 1, file_);
    ++written;
  }
  pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(written));
  std::fflush(file_);
  lines_written_.fetch_add(written);
}

void CanLogger::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait_for(lock, std::chrono::milliseconds(flush_period_ms_),
                   [&] { return stop_ || flush_requests_ > flush_done_; });
    const std::uint64_t requested = flush_requests_;
    if (stop_) {
      // The producers have stopped (destruction contract): everything held can be written.
      (void)drain(true);
      return;
    }
    const std::int64_t horizon = drain(false);
    if (requested > flush_done_) {
      // A flush covers every record pushed before it, i.e. stamped at or before this drain's
      // horizon. One is held back only while some channel was caught mid-push; that lasts
      // nanoseconds, so drain again until none is left.
      while (!pending_.empty() && pending_.front().first.timestamp_ns <= horizon) {
        std::this_thread::yield();
        (void)drain(false);
      }
    }
    flush_done_ = requested;
    flushed_.notify_all();
  }
}

LoggedBus::LoggedBus(std::unique_ptr<CanBus> inner, CanLogger& logger)
    : inner_(std::move(inner)), channel_(logger.add_channel(inner_->name())) {}

SendStatus LoggedBus::send(const CanFrame& frame) noexcept {
  const SendStatus status = inner_->send(frame);
  if (status == SendStatus::kOk) (void)channel_.push(frame);
  return status;
}

bool LoggedBus::receive(CanFrame& out) noexcept {
  if (!inner_->receive(out)) return false;
  (void)channel_.push(out);
  return true;
}

}  // namespace rhp::hal::can
