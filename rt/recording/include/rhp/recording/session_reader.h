#pragma once
// Reading a recorded session (format.h, docs/session-format.md): the manifest, each stream's
// records in order, and the checker behind `rhp session check`.
//
//   const Manifest manifest = read_manifest(dir);            // throws SessionError
//   StreamReader reader(dir + "/telemetry.rec");             // throws SessionError
//   Record record;
//   while (reader.next(record) == ReadResult::kRecord) { ... record.payload ... }
//   // then kEnd (sound), kTornTail (a partial last record: accepted) or kCorrupt (an error).
//
// A torn tail is a last record cut short by the end of the file (the writer died mid-record):
// fewer bytes left than a record header, or a sound header whose record extends past the end.
// Anything else that breaks the framing — a wrong sync word, a header or payload CRC mismatch, a
// length over kMaxPayloadBytes — is corruption, reported with the file and byte offset.

#include <cstdint>
#include <cstdio>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rhp/recording/format.h"

namespace rhp::recording {

/// The parsed manifest.json.
struct Manifest {
  int format_version = 0;
  std::string software_version;
  std::string model_hash;
  std::string config_text;
  /// Command-line settings over config_text (dotted key -> value as text); empty when the
  /// session ran the file as it is (or was written before overrides were recorded).
  std::map<std::string, std::string> overrides;
  std::string runtime_clock;  ///< "monotonic" or "other"
  std::int64_t start_runtime_ns = 0;
  std::int64_t wall_minus_runtime_ns = 0;
  std::string start_wall_utc;
  std::map<Stream, std::string> stream_files;  ///< stream -> file name in the directory
  std::optional<std::string> can_log;          ///< file name, when the session logs CAN
  int flush_period_ms = 0;
  int sync_period_ms = 0;
};

/// Reads and validates `<dir>/manifest.json`. Throws SessionError naming the file and the field
/// (missing, wrong type, unsupported value).
[[nodiscard]] Manifest read_manifest(const std::string& directory);
/// Validates manifest text; `source` names it in errors.
[[nodiscard]] Manifest parse_manifest(const std::string& text, const std::string& source);

struct Record {
  std::uint64_t offset = 0;  ///< byte offset of the record's sync word in its file
  std::uint16_t type = 0;
  std::int64_t stamp_ns = 0;  ///< runtime clock
  std::string payload;
};

enum class ReadResult {
  kRecord,    ///< `out` holds the next record
  kEnd,       ///< the file ends after the previous record
  kTornTail,  ///< the file ends inside a record: problem() says where; nothing follows
  kCorrupt,   ///< a record is damaged: problem() names the offset; reading stops
};

/// Iterates one stream file's records in order (file order is stamp order).
class StreamReader {
 public:
  /// Opens `path` and checks its file header. Throws SessionError naming the file and what is
  /// wrong (cannot open, bad magic, version, stream name, header CRC).
  explicit StreamReader(const std::string& path);
  ~StreamReader();
  StreamReader(const StreamReader&) = delete;
  StreamReader& operator=(const StreamReader&) = delete;

  [[nodiscard]] ReadResult next(Record& out);

  [[nodiscard]] Stream stream() const noexcept { return stream_; }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  [[nodiscard]] std::uint64_t file_bytes() const noexcept { return size_; }
  /// Offset of the next record, or of the torn/corrupt one after kTornTail/kCorrupt.
  [[nodiscard]] std::uint64_t offset() const noexcept { return offset_; }
  /// "<path>: offset N: <reason>" after kTornTail or kCorrupt.
  [[nodiscard]] const std::string& problem() const noexcept { return problem_; }

 private:
  ReadResult stop(ReadResult result, const std::string& reason);

  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t size_ = 0;
  std::uint64_t offset_ = 0;
  Stream stream_ = Stream::kScene;
  std::string problem_;
  ReadResult final_ = ReadResult::kRecord;
};

/// Calls `visit(const Record&)` for every record of the stream file `path`, in order. A torn tail
/// (a killed writer's last partial record) ends the stream: returns its problem() text, "" for a
/// clean end. A damaged record throws SessionError naming the file and offset.
template <class Visit>
std::string for_each_record(const std::string& path, Visit&& visit) {
  StreamReader reader(path);
  Record record;
  for (;;) {
    const ReadResult result = reader.next(record);
    if (result == ReadResult::kRecord) {
      visit(static_cast<const Record&>(record));
      continue;
    }
    if (result == ReadResult::kCorrupt) throw SessionError(reader.problem());
    return result == ReadResult::kTornTail ? reader.problem() : std::string();
  }
}

struct StreamReport {
  std::string name;
  std::string file;
  std::uint64_t records = 0;
  std::uint64_t file_bytes = 0;
  std::int64_t first_stamp_ns = 0;  ///< valid when records > 0
  std::int64_t last_stamp_ns = 0;
  bool torn_tail = false;
  std::uint64_t torn_offset = 0;
  std::uint64_t torn_bytes = 0;  ///< bytes of the partial record (lost)
  std::string error;             ///< empty when the stream is sound
};

struct CanLogReport {
  bool expected = false;  ///< the manifest names a CAN log
  std::string file;
  std::uint64_t frames = 0;
  std::int64_t first_stamp_ns = 0;  ///< as written (wall-clock based)
  std::int64_t last_stamp_ns = 0;
  bool torn_tail = false;  ///< a last line without its newline, not counted
  std::string error;
};

struct SessionReport {
  std::string directory;
  std::optional<Manifest> manifest;
  std::vector<StreamReport> streams;
  CanLogReport can_log;
  bool closed_cleanly = false;        ///< the events stream ends with the recorder's end record
  std::uint64_t records_dropped = 0;  ///< the producers' drops, as the recorder noted them
  std::vector<std::string> errors;    ///< every problem, each naming its file (and offset)
  [[nodiscard]] bool ok() const noexcept { return errors.empty(); }
};

/// Checks a whole session: the manifest, every stream (framing, CRCs, stamps never decreasing
/// and not before the manifest's start, JSON payloads that parse, camera headers), and the CAN
/// log (every line parses, stamps never decrease). A torn tail is accepted and reported.
[[nodiscard]] SessionReport check_session(const std::string& directory);
/// Human-readable report, one line per stream.
[[nodiscard]] std::string format_report(const SessionReport& report);
/// The report as JSON text.
[[nodiscard]] std::string report_json(const SessionReport& report);

}  // namespace rhp::recording
