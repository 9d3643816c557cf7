#pragma once
// SessionRecorder: writes one session directory (format.h, docs/session-format.md) from
// producers on any thread, the real-time control thread included.
//
// Real-time contract (Producer::try_record): no allocation, no lock, no system call besides the
// clock read (vDSO), a bounded copy into a pre-allocated fixed-size slot and a few atomic
// operations. A full ring or a payload larger than the slot drops the record and counts it
// (Producer::dropped); the writer then records the producer's drop count into the events stream
// (type kRecorderDropsType), so a session says what it lost. Each Producer is used by exactly
// one thread at a time.
//
// Stamps. The record's stamp is taken by try_record on the recorder's clock (the process's time
// base) at hand-over; an event's own time (a camera's capture stamp, a cycle's wake-up) belongs
// in the payload. Stamps never decrease within a stream, across producers (threads): the writer
// holds a record back until no producer can still hand over an earlier one. Each drain it
// publishes a horizon T (its clock reading); a producer stamps no earlier than the horizon it
// reads and flags itself in flight around stamp-and-push. A producer seen idle after T can only
// stamp >= T from then on; one seen in flight can only stamp >= its newest visible record. The
// writer writes, in stamp order, the records at or below the minimum of those bounds (seq_cst on
// the flag and the horizon gives the single total order the argument needs).
//
// Durability. One writer thread drains every flush_period_ms and hands each stream's new bytes
// to the kernel with write(2): a record handed over at time t is in the file, and survives the
// process being killed (SIGKILL, abort), by t + flush_period_ms + the drain's own time, unless a
// producer stays in flight (preempted mid-push) that long. Every sync_period_ms the writer also
// fdatasyncs the files (survives power loss from then on). A crash leaves at most one partial
// record at the end of each stream file (a torn tail, which the reader detects and reports).
//
// Errors. Setup (constructor, add_producer) throws SessionError. A write or sync failure on the
// writer thread (a full disk, an I/O error) is never thrown at producers: status() reports it
// with the file and errno text, the writer stops writing, and every later record is counted in
// status().records_lost.

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "rhp/lockfree/clock.h"
#include "rhp/lockfree/spsc_queue.h"
#include "rhp/recording/format.h"

namespace rhp::recording {

/// What the manifest says about the run besides the recorder's own facts.
struct SessionInfo {
  std::string config_text;       ///< the configuration the run used, verbatim (e.g. cell.yaml)
  std::string model_hash;        ///< the heuristic model's hash; empty if none
  std::string software_version;  ///< e.g. `git describe` of the build
  /// Settings given on the command line that override `config_text`: the file's dotted key
  /// (e.g. "executive.lead_ms") -> the value in the file's units, as text. A replay applies them
  /// after reading the file, so it runs what the session ran.
  std::map<std::string, std::string> overrides;
  /// True if the caller logs CAN traffic into can_log_path() (hal::can::CanLogger): the manifest
  /// then names the log and the checker requires it.
  bool can_log = false;
};

struct RecorderOptions {
  std::string directory;  ///< created (its parent must exist); must not exist or be empty
  SessionInfo info;
  int flush_period_ms = 20;   ///< writer's drain period, [1, 1000]
  int sync_period_ms = 1000;  ///< fdatasync period, [0 (never), 60000]
  /// The session's runtime clock (must outlive the recorder); nullptr: the monotonic clock.
  const lockfree::Clock* clock = nullptr;
  /// CPUs the writer thread may run on; empty: no affinity. Keep the writer (its system calls
  /// and page-cache work) off the control thread's core.
  std::vector<int> writer_cpus;
};

struct ProducerOptions {
  std::string name;               ///< unique within the session, named in drop records
  std::size_t slot_bytes = 1024;  ///< largest payload, [16, kMaxPayloadBytes]
  std::size_t slots = 1024;       ///< ring capacity, a power of two in [2, 1 << 20]
};

struct RecorderStatus {
  bool ok = true;
  std::string error;               ///< the first write/sync failure (file: errno text)
  std::uint64_t records_lost = 0;  ///< drained after the failure and not written
};

class SessionRecorder {
 public:
  /// One producer's ring of fixed-size slots. Exactly one thread hands records over at a time.
  class Producer {
   public:
    Producer(const Producer&) = delete;
    Producer& operator=(const Producer&) = delete;

    /// Stamps now and queues `payload` as a record of `type` in `stream`. Wait-free; false (and
    /// counted in dropped()) if the ring is full or the payload exceeds slot_bytes.
    [[nodiscard]] bool try_record(Stream stream, std::uint16_t type,
                                  std::string_view payload) noexcept {
      return try_record_parts(stream, type, &payload, 1);
    }
    /// A camera frame: the fixed header (format.h) then the encoded image, in one record.
    [[nodiscard]] bool try_record_camera(std::uint16_t type, const CameraFrameHeader& header,
                                         std::string_view encoded) noexcept;
    /// The concatenation of `count` parts as one payload.
    [[nodiscard]] bool try_record_parts(Stream stream, std::uint16_t type,
                                        const std::string_view* parts, std::size_t count) noexcept;

    /// Records refused (full ring or oversize) since creation; any thread.
    [[nodiscard]] std::uint64_t dropped() const noexcept {
      return dropped_.load(std::memory_order_relaxed);
    }
    [[nodiscard]] const std::string& name() const noexcept { return name_; }
    [[nodiscard]] std::size_t slot_bytes() const noexcept { return slot_bytes_; }

   private:
    friend class SessionRecorder;
    Producer(const ProducerOptions& options, SessionRecorder& recorder);

    // Slot layout: stamp i64, payload length u32, type u16, stream u8, pad, then the payload.
    static constexpr std::size_t kSlotHeaderBytes = 16;
    [[nodiscard]] unsigned char* slot(std::uint64_t index) noexcept {
      return storage_.data() + (index & mask_) * stride_;
    }

    std::string name_;
    SessionRecorder& recorder_;
    std::size_t slot_bytes_;
    std::size_t stride_;
    std::uint64_t mask_;
    std::vector<unsigned char> storage_;
    // Writer-owned line.
    alignas(lockfree::kCacheLineBytes) std::atomic<std::uint64_t> head_{0};
    std::uint64_t visible_tail_ = 0;              ///< tail seen by the current drain
    std::int64_t newest_seen_stamp_ = INT64_MIN;  ///< stamp of the newest record the writer saw
    std::uint64_t reported_drops_ = 0;
    // Producer-owned line.
    alignas(lockfree::kCacheLineBytes) std::atomic<std::uint64_t> tail_{0};
    std::uint64_t head_cache_ = 0;
    std::atomic<bool> in_flight_{false};
    std::atomic<std::uint64_t> dropped_{0};
  };

  /// Creates the directory, writes the manifest (atomically), creates every stream file with its
  /// header and starts the writer thread. Throws SessionError naming the path on failure (or the
  /// CPUs the writer could not be placed on) and std::invalid_argument naming the option on a
  /// bad option.
  explicit SessionRecorder(const RecorderOptions& options);
  /// stop().
  ~SessionRecorder();
  SessionRecorder(const SessionRecorder&) = delete;
  SessionRecorder& operator=(const SessionRecorder&) = delete;

  /// Adds a producer (allocates its ring). Set-up time, any thread; the producer lives as long
  /// as the recorder. Throws std::invalid_argument on bad options or a duplicate name.
  Producer& add_producer(const ProducerOptions& options);

  /// Blocks until every record handed over before the call is written to the kernel.
  void flush();
  /// Writes out everything queued, records the session's end (events, kRecorderEndType),
  /// fdatasyncs and closes the files. Producers must have stopped handing records over.
  /// Idempotent.
  void stop();

  /// Any thread except a producer's real-time one: it may wait for a drain in progress.
  [[nodiscard]] RecorderStatus status() const;
  /// Records of `stream` written to the kernel so far (any thread).
  [[nodiscard]] std::uint64_t records_written(Stream stream) const noexcept {
    return written_[static_cast<std::size_t>(stream)].load(std::memory_order_acquire);
  }
  /// Records refused by all producers (may wait for a drain in progress, like status()).
  [[nodiscard]] std::uint64_t records_dropped() const;
  [[nodiscard]] const std::string& directory() const noexcept { return directory_; }
  /// Where a hal::can::CanLogger should write the session's CAN log.
  [[nodiscard]] std::string can_log_path() const;
  /// The runtime clock at start, and wall - runtime then (both as in the manifest).
  [[nodiscard]] std::int64_t start_runtime_ns() const noexcept { return start_runtime_ns_; }
  [[nodiscard]] std::int64_t wall_minus_runtime_ns() const noexcept { return wall_offset_ns_; }

 private:
  struct StreamFile {
    int fd = -1;
    std::string path;
    std::vector<unsigned char> buffer;  ///< encoded, not yet written (writer thread)
    std::uint64_t buffered_records = 0;
  };

  void write_manifest(const RecorderOptions& options);
  void open_streams();
  void run();
  /// Moves every record no producer can still precede into the stream buffers, then writes them.
  /// With `everything`, all queued records (the producers have stopped).
  void drain(bool everything);
  void note_drops();
  void append(Producer& producer, std::uint64_t index);
  void write_buffers();
  void sync_files();
  void fail(const std::string& message);

  std::string directory_;
  const lockfree::Clock& clock_;
  int flush_period_ms_;
  int sync_period_ms_;
  std::int64_t start_runtime_ns_ = 0;
  std::int64_t wall_offset_ns_ = 0;
  bool can_log_ = false;
  alignas(lockfree::kCacheLineBytes) std::atomic<std::int64_t> horizon_ns_{INT64_MIN};
  std::atomic<std::uint64_t> written_[kStreamCount] = {};
  StreamFile files_[kStreamCount];

  mutable std::mutex mutex_;  ///< producers_ (set-up), the flush/stop handshake, the status
  std::condition_variable wake_;
  std::condition_variable flushed_;
  std::deque<std::unique_ptr<Producer>> producers_;
  Producer* own_ = nullptr;  ///< the writer's own producer (drop and end records)
  std::uint64_t flush_requests_ = 0;
  std::uint64_t flush_done_ = 0;
  bool stop_ = false;
  bool stopped_ = false;
  std::atomic<bool> failed_{false};
  std::string error_;
  std::atomic<std::uint64_t> records_lost_{0};
  std::int64_t last_sync_ns_ = 0;
  std::thread writer_;
};

}  // namespace rhp::recording
