#include "rhp/recording/session_recorder.h"

#include <dirent.h>
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace rhp::recording {

namespace {

std::string errno_text(int error) {
  return std::strerror(error);
}

/// True if `path` is a directory holding nothing but "." and "..".
bool directory_is_empty(const std::string& path) {
  DIR* dir = opendir(path.c_str());
  if (dir == nullptr) return false;
  bool empty = true;
  while (const dirent* entry = readdir(dir)) {
    if (std::strcmp(entry->d_name, ".") != 0 && std::strcmp(entry->d_name, "..") != 0) {
      empty = false;
      break;
    }
  }
  closedir(dir);
  return empty;
}

/// write(2) of all `size` bytes (retries short writes and EINTR). 0 or the errno.
int write_all(int fd, const unsigned char* data, std::size_t size) noexcept {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return 0;
}

std::string utc_text(std::int64_t wall_ns) {
  const auto seconds = static_cast<time_t>(wall_ns / lockfree::kNsPerSecond);
  tm parts{};
  gmtime_r(&seconds, &parts);
  char text[64];
  std::snprintf(text, sizeof text, "%04d-%02d-%02dT%02d:%02d:%02d.%06ldZ", parts.tm_year + 1900,
                parts.tm_mon + 1, parts.tm_mday, parts.tm_hour, parts.tm_min, parts.tm_sec,
                static_cast<long>((wall_ns % lockfree::kNsPerSecond) / 1000));
  return text;
}

bool is_power_of_two(std::size_t v) {
  return v >= 2 && (v & (v - 1)) == 0;
}

}  // namespace

// ---- Producer ----

SessionRecorder::Producer::Producer(const ProducerOptions& options, SessionRecorder& recorder)
    : name_(options.name),
      recorder_(recorder),
      slot_bytes_(options.slot_bytes),
      stride_((kSlotHeaderBytes + options.slot_bytes + lockfree::kCacheLineBytes - 1) /
              lockfree::kCacheLineBytes * lockfree::kCacheLineBytes),
      mask_(options.slots - 1),
      storage_(stride_ * options.slots) {}

bool SessionRecorder::Producer::try_record_parts(Stream stream, std::uint16_t type,
                                                 const std::string_view* parts,
                                                 std::size_t count) noexcept {
  std::size_t total = 0;
  for (std::size_t i = 0; i < count; ++i) total += parts[i].size();
  const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
  if (total > slot_bytes_ || static_cast<std::size_t>(stream) >= kStreamCount) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  if (tail - head_cache_ > mask_) {
    head_cache_ = head_.load(std::memory_order_acquire);
    if (tail - head_cache_ > mask_) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
  }
  // In flight from before the stamp is taken until the record is visible (see the header's
  // "Stamps"): seq_cst, so the writer's horizon store and its read of this flag are ordered with
  // this store and the horizon load below in one total order.
  in_flight_.store(true, std::memory_order_seq_cst);
  const std::int64_t stamp =
      std::max(recorder_.clock_.now_ns(), recorder_.horizon_ns_.load(std::memory_order_seq_cst));
  unsigned char* s = slot(tail);
  put_u64(s, static_cast<std::uint64_t>(stamp));
  put_u32(s + 8, static_cast<std::uint32_t>(total));
  put_u16(s + 12, type);
  s[14] = static_cast<unsigned char>(stream);
  unsigned char* out = s + kSlotHeaderBytes;
  for (std::size_t i = 0; i < count; ++i) {
    if (!parts[i].empty()) std::memcpy(out, parts[i].data(), parts[i].size());
    out += parts[i].size();
  }
  tail_.store(tail + 1, std::memory_order_release);
  in_flight_.store(false, std::memory_order_seq_cst);
  return true;
}

bool SessionRecorder::Producer::try_record_camera(std::uint16_t type,
                                                  const CameraFrameHeader& header,
                                                  std::string_view encoded) noexcept {
  unsigned char fixed[kCameraHeaderBytes];
  encode_camera_header(header, fixed);
  const std::string_view parts[2] = {
      std::string_view(reinterpret_cast<const char*>(fixed), sizeof fixed), encoded};
  return try_record_parts(Stream::kCamera, type, parts, 2);
}

// ---- SessionRecorder ----

SessionRecorder::SessionRecorder(const RecorderOptions& options)
    : directory_(options.directory),
      clock_(options.clock != nullptr ? *options.clock : lockfree::monotonic_clock()),
      flush_period_ms_(options.flush_period_ms),
      sync_period_ms_(options.sync_period_ms),
      can_log_(options.info.can_log) {
  if (directory_.empty()) throw std::invalid_argument("recorder: directory is empty");
  if (flush_period_ms_ < 1 || flush_period_ms_ > 1000) {
    throw std::invalid_argument("recorder: flush_period_ms = " + std::to_string(flush_period_ms_) +
                                " is outside [1, 1000]");
  }
  if (sync_period_ms_ < 0 || sync_period_ms_ > 60000) {
    throw std::invalid_argument("recorder: sync_period_ms = " + std::to_string(sync_period_ms_) +
                                " is outside [0, 60000]");
  }
  if (::mkdir(directory_.c_str(), 0755) != 0) {
    const int error = errno;
    if (error != EEXIST || !directory_is_empty(directory_)) {
      throw SessionError(
          directory_ + ": cannot create the session directory: " +
          (error == EEXIST ? std::string("it exists and is not empty") : errno_text(error)));
    }
  }
  write_manifest(options);
  open_streams();
  own_ = &add_producer({"recorder", 4096, 64});
  last_sync_ns_ = clock_.now_ns();
  writer_ = std::thread([this] { run(); });
  if (!options.writer_cpus.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    std::string cpus;
    for (const int cpu : options.writer_cpus) {
      if (cpu >= 0 && cpu < CPU_SETSIZE) CPU_SET(cpu, &set);
      cpus += (cpus.empty() ? "" : ",") + std::to_string(cpu);
    }
    const int error = pthread_setaffinity_np(writer_.native_handle(), sizeof set, &set);
    if (error != 0) {
      stop();
      throw SessionError(directory_ + ": cannot place the writer thread on CPUs " + cpus + ": " +
                         errno_text(error));
    }
  }
}

SessionRecorder::~SessionRecorder() {
  stop();
}

void SessionRecorder::write_manifest(const RecorderOptions& options) {
  start_runtime_ns_ = clock_.now_ns();
  // The monotonic clock's offset is measured bracketed (tight); any other runtime clock (virtual
  // time in a replay) is mapped to wall time by one read of each.
  wall_offset_ns_ = dynamic_cast<const lockfree::MonotonicClock*>(&clock_) != nullptr
                        ? lockfree::wall_minus_monotonic_ns()
                        : lockfree::realtime_now_ns() - start_runtime_ns_;
  nlohmann::json manifest;
  manifest["format"] = std::string(kFormatName);
  manifest["format_version"] = kFormatVersion;
  manifest["software_version"] = options.info.software_version;
  manifest["model_hash"] = options.info.model_hash;
  manifest["config"] = options.info.config_text;
  manifest["overrides"] = nlohmann::json(options.info.overrides);
  manifest["clock"] = {
      {"runtime_clock",
       dynamic_cast<const lockfree::MonotonicClock*>(&clock_) != nullptr ? "monotonic" : "other"},
      {"start_runtime_ns", start_runtime_ns_},
      {"wall_minus_runtime_ns", wall_offset_ns_},
      {"start_wall_utc", utc_text(start_runtime_ns_ + wall_offset_ns_)}};
  nlohmann::json streams = nlohmann::json::object();
  for (const Stream stream : kAllStreams) streams[to_string(stream)] = stream_file_name(stream);
  manifest["streams"] = streams;
  manifest["can_log"] = can_log_ ? nlohmann::json(std::string(kCanLogFile)) : nlohmann::json();
  manifest["recorder"] = {{"flush_period_ms", flush_period_ms_},
                          {"sync_period_ms", sync_period_ms_}};
  const std::string text = manifest.dump(2) + "\n";

  const std::string final_path = directory_ + "/" + std::string(kManifestFile);
  const std::string temp_path = final_path + ".tmp";
  const int fd = ::open(temp_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw SessionError(temp_path + ": cannot create: " + errno_text(errno));
  int error = write_all(fd, reinterpret_cast<const unsigned char*>(text.data()), text.size());
  if (error == 0 && ::fsync(fd) != 0) error = errno;
  ::close(fd);
  if (error != 0) throw SessionError(temp_path + ": cannot write: " + errno_text(error));
  if (::rename(temp_path.c_str(), final_path.c_str()) != 0) {
    throw SessionError(final_path + ": cannot rename into place: " + errno_text(errno));
  }
  // The rename is durable only once the directory entry is.
  const int dir_fd = ::open(directory_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    (void)::fsync(dir_fd);
    ::close(dir_fd);
  }
}

void SessionRecorder::open_streams() {
  for (const Stream stream : kAllStreams) {
    StreamFile& file = files_[static_cast<std::size_t>(stream)];
    file.path = directory_ + "/" + stream_file_name(stream);
    file.fd = ::open(file.path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0644);
    if (file.fd < 0) throw SessionError(file.path + ": cannot create: " + errno_text(errno));
    unsigned char header[kFileHeaderBytes];
    encode_file_header(stream, header);
    const int error = write_all(file.fd, header, sizeof header);
    if (error != 0) throw SessionError(file.path + ": cannot write: " + errno_text(error));
    file.buffer.reserve(256 * 1024);
  }
}

SessionRecorder::Producer& SessionRecorder::add_producer(const ProducerOptions& options) {
  if (options.name.empty()) throw std::invalid_argument("recorder: producer name is empty");
  if (options.slot_bytes < 16 || options.slot_bytes > kMaxPayloadBytes) {
    throw std::invalid_argument("recorder: producer '" + options.name +
                                "': slot_bytes = " + std::to_string(options.slot_bytes) +
                                " is outside [16, " + std::to_string(kMaxPayloadBytes) + "]");
  }
  if (!is_power_of_two(options.slots) || options.slots > (1u << 20)) {
    throw std::invalid_argument("recorder: producer '" + options.name +
                                "': slots = " + std::to_string(options.slots) +
                                " is not a power of two in [2, 1048576]");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& p : producers_) {
    if (p->name() == options.name) {
      throw std::invalid_argument("recorder: producer name '" + options.name +
                                  "' is already taken");
    }
  }
  producers_.push_back(std::unique_ptr<Producer>(new Producer(options, *this)));
  return *producers_.back();
}

void SessionRecorder::flush() {
  std::unique_lock<std::mutex> lock(mutex_);
  if (stopped_ || !writer_.joinable()) return;
  const std::uint64_t ticket = ++flush_requests_;
  wake_.notify_all();
  flushed_.wait(lock, [&] { return flush_done_ >= ticket || stopped_; });
}

void SessionRecorder::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopped_) return;
    stop_ = true;
  }
  wake_.notify_all();
  if (writer_.joinable()) writer_.join();
  for (StreamFile& file : files_) {
    if (file.fd >= 0) {
      ::close(file.fd);
      file.fd = -1;
    }
  }
  std::lock_guard<std::mutex> lock(mutex_);
  stopped_ = true;
  flushed_.notify_all();
}

RecorderStatus SessionRecorder::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  RecorderStatus status;
  status.ok = !failed_.load();
  status.error = error_;
  status.records_lost = records_lost_.load();
  return status;
}

std::uint64_t SessionRecorder::records_dropped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::uint64_t total = 0;
  for (const auto& p : producers_) total += p->dropped();
  return total;
}

std::string SessionRecorder::can_log_path() const {
  return directory_ + "/" + std::string(kCanLogFile);
}

void SessionRecorder::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait_for(lock, std::chrono::milliseconds(flush_period_ms_),
                   [&] { return stop_ || flush_requests_ != flush_done_; });
    const bool stopping = stop_;
    const std::uint64_t requests = flush_requests_;
    note_drops();
    drain(stopping);
    if (stopping) {
      std::uint64_t total[kStreamCount];
      for (std::size_t i = 0; i < kStreamCount; ++i) total[i] = written_[i].load();
      nlohmann::json end;
      nlohmann::json counts = nlohmann::json::object();
      for (const Stream stream : kAllStreams) {
        counts[to_string(stream)] = total[static_cast<std::size_t>(stream)];
      }
      std::uint64_t dropped = 0;
      for (const auto& p : producers_) dropped += p->dropped();
      end["records_written"] = counts;
      end["records_dropped"] = dropped;
      end["records_lost"] = records_lost_.load();
      const std::string text = end.dump();
      (void)own_->try_record(Stream::kEvents, kRecorderEndType, text);
      drain(true);
      sync_files();
    } else if (sync_period_ms_ > 0 &&
               clock_.now_ns() - last_sync_ns_ >= std::int64_t{sync_period_ms_} * 1'000'000) {
      sync_files();
    }
    flush_done_ = requests;
    flushed_.notify_all();
    if (stopping) return;
  }
}

void SessionRecorder::note_drops() {
  for (const auto& p : producers_) {
    if (p.get() == own_) continue;
    const std::uint64_t dropped = p->dropped();
    if (dropped == p->reported_drops_) continue;
    const nlohmann::json note = {{"producer", p->name()},
                                 {"dropped_total", dropped},
                                 {"dropped_since_last", dropped - p->reported_drops_}};
    if (own_->try_record(Stream::kEvents, kRecorderDropsType, note.dump())) {
      p->reported_drops_ = dropped;
    }
  }
}

void SessionRecorder::drain(bool everything) {
  const std::int64_t horizon =
      std::max(clock_.now_ns(), horizon_ns_.load(std::memory_order_relaxed));
  horizon_ns_.store(horizon, std::memory_order_seq_cst);
  std::int64_t bound = INT64_MAX;
  for (const auto& p : producers_) {
    const bool busy = p->in_flight_.load(std::memory_order_seq_cst);
    p->visible_tail_ = p->tail_.load(std::memory_order_acquire);
    const std::uint64_t head = p->head_.load(std::memory_order_relaxed);
    if (p->visible_tail_ > head) {
      p->newest_seen_stamp_ = static_cast<std::int64_t>(get_u64(p->slot(p->visible_tail_ - 1)));
    }
    if (!everything) bound = std::min(bound, busy ? p->newest_seen_stamp_ : horizon);
  }
  // Merge the producers' rings (each in stamp order) by stamp, up to the bound.
  while (true) {
    Producer* next = nullptr;
    std::int64_t next_stamp = INT64_MAX;
    for (const auto& p : producers_) {
      const std::uint64_t head = p->head_.load(std::memory_order_relaxed);
      if (head == p->visible_tail_) continue;
      const auto stamp = static_cast<std::int64_t>(get_u64(p->slot(head)));
      if (next == nullptr || stamp < next_stamp) {
        next = p.get();
        next_stamp = stamp;
      }
    }
    if (next == nullptr || next_stamp > bound) break;
    const std::uint64_t head = next->head_.load(std::memory_order_relaxed);
    append(*next, head);
    // release: the slot's bytes are consumed before the producer may overwrite them.
    next->head_.store(head + 1, std::memory_order_release);
  }
  write_buffers();
}

void SessionRecorder::append(Producer& producer, std::uint64_t index) {
  const unsigned char* s = producer.slot(index);
  const std::size_t stream = s[14];
  if (failed_.load(std::memory_order_relaxed)) {
    records_lost_.fetch_add(1);
    return;
  }
  const std::int64_t stamp = static_cast<std::int64_t>(get_u64(s));
  const std::uint32_t length = get_u32(s + 8);
  const std::uint16_t type = get_u16(s + 12);
  StreamFile& file = files_[stream];
  const std::size_t at = file.buffer.size();
  file.buffer.resize(at + kRecordHeaderBytes + length + kRecordTrailerBytes);
  unsigned char* out = file.buffer.data() + at;
  encode_record_header(length, type, stamp, out);
  std::memcpy(out + kRecordHeaderBytes, s + Producer::kSlotHeaderBytes, length);
  put_u32(out + kRecordHeaderBytes + length, crc32c(s + Producer::kSlotHeaderBytes, length));
  ++file.buffered_records;
}

void SessionRecorder::write_buffers() {
  for (std::size_t i = 0; i < kStreamCount; ++i) {
    StreamFile& file = files_[i];
    if (file.buffer.empty()) continue;
    if (!failed_.load(std::memory_order_relaxed)) {
      const int error = write_all(file.fd, file.buffer.data(), file.buffer.size());
      if (error == 0) {
        written_[i].fetch_add(file.buffered_records, std::memory_order_release);
      } else {
        records_lost_.fetch_add(file.buffered_records);
        fail(file.path + ": write failed: " + errno_text(error));
      }
    } else {
      records_lost_.fetch_add(file.buffered_records);
    }
    file.buffer.clear();
    file.buffered_records = 0;
  }
}

void SessionRecorder::sync_files() {
  last_sync_ns_ = clock_.now_ns();
  if (failed_.load(std::memory_order_relaxed)) return;
  for (const StreamFile& file : files_) {
    if (file.fd >= 0 && ::fdatasync(file.fd) != 0) {
      fail(file.path + ": fdatasync failed: " + errno_text(errno));
      return;
    }
  }
}

void SessionRecorder::fail(const std::string& message) {
  // Called on the writer thread with mutex_ held.
  if (failed_.load()) return;
  error_ = message;
  failed_.store(true);
}

}  // namespace rhp::recording
