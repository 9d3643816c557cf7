#include "rhp/recording/session_reader.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rhp/hal/can/can_log.h"

namespace rhp::recording {

namespace {

using nlohmann::json;

std::string offset_text(std::uint64_t offset) {
  return "offset " + std::to_string(offset);
}

const json& require(const json& object, const char* field, json::value_t type,
                    const char* type_name, const std::string& source) {
  const auto it = object.find(field);
  if (it == object.end()) throw SessionError(source + ": field '" + field + "' is missing");
  const bool integer_ok = type == json::value_t::number_integer &&
                          (it->is_number_integer() || it->is_number_unsigned());
  if (it->type() != type && !integer_ok) {
    throw SessionError(source + ": field '" + field + "' must be " + type_name + ", not " +
                       it->dump());
  }
  return *it;
}

}  // namespace

// ---- manifest ----

Manifest parse_manifest(const std::string& text, const std::string& source) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    throw SessionError(source + ": not valid JSON: " + e.what());
  }
  if (!root.is_object()) throw SessionError(source + ": must be a JSON object");
  const std::string format =
      require(root, "format", json::value_t::string, "a string", source).get<std::string>();
  if (format != kFormatName) {
    throw SessionError(source + ": field 'format' is \"" + format + "\", expected \"" +
                       std::string(kFormatName) + "\"");
  }
  Manifest m;
  const json& version =
      require(root, "format_version", json::value_t::number_integer, "an integer", source);
  m.format_version = version.get<int>();
  if (m.format_version != kFormatVersion) {
    throw SessionError(source + ": field 'format_version' is " + version.dump() +
                       ", this reader supports " + std::to_string(kFormatVersion));
  }
  m.software_version = require(root, "software_version", json::value_t::string, "a string", source)
                           .get<std::string>();
  m.model_hash =
      require(root, "model_hash", json::value_t::string, "a string", source).get<std::string>();
  m.config_text =
      require(root, "config", json::value_t::string, "a string", source).get<std::string>();
  if (const auto it = root.find("overrides"); it != root.end() && !it->is_null()) {
    if (!it->is_object())
      throw SessionError(source + ": field 'overrides' must be an object of strings");
    for (const auto& [key, value] : it->items()) {
      if (!value.is_string())
        throw SessionError(source + ": field 'overrides." + key + "' must be a string, is " +
                           value.dump());
      m.overrides[key] = value.get<std::string>();
    }
  }
  const json& clock = require(root, "clock", json::value_t::object, "an object", source);
  const std::string clock_source = source + ": clock";
  m.runtime_clock = require(clock, "runtime_clock", json::value_t::string, "a string", clock_source)
                        .get<std::string>();
  m.start_runtime_ns =
      require(clock, "start_runtime_ns", json::value_t::number_integer, "an integer", clock_source)
          .get<std::int64_t>();
  m.wall_minus_runtime_ns = require(clock, "wall_minus_runtime_ns", json::value_t::number_integer,
                                    "an integer", clock_source)
                                .get<std::int64_t>();
  m.start_wall_utc =
      require(clock, "start_wall_utc", json::value_t::string, "a string", clock_source)
          .get<std::string>();
  const json& streams = require(root, "streams", json::value_t::object, "an object", source);
  for (auto it = streams.begin(); it != streams.end(); ++it) {
    const std::optional<Stream> stream = parse_stream(it.key());
    if (!stream) {
      throw SessionError(source + ": field 'streams' names an unknown stream '" + it.key() + "'");
    }
    if (!it->is_string() || it->get<std::string>().empty() ||
        it->get<std::string>().find('/') != std::string::npos) {
      throw SessionError(source + ": field 'streams." + it.key() +
                         "' must be a file name in the session directory, not " + it->dump());
    }
    m.stream_files[*stream] = it->get<std::string>();
  }
  const auto can_log = root.find("can_log");
  if (can_log == root.end()) throw SessionError(source + ": field 'can_log' is missing");
  if (can_log->is_string()) {
    m.can_log = can_log->get<std::string>();
  } else if (!can_log->is_null()) {
    throw SessionError(source + ": field 'can_log' must be a file name or null, not " +
                       can_log->dump());
  }
  const json& recorder = require(root, "recorder", json::value_t::object, "an object", source);
  m.flush_period_ms = require(recorder, "flush_period_ms", json::value_t::number_integer,
                              "an integer", source + ": recorder")
                          .get<int>();
  m.sync_period_ms = require(recorder, "sync_period_ms", json::value_t::number_integer,
                             "an integer", source + ": recorder")
                         .get<int>();
  return m;
}

Manifest read_manifest(const std::string& directory) {
  const std::string path = directory + "/" + std::string(kManifestFile);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SessionError(path + ": cannot open: " + std::strerror(errno));
  std::stringstream text;
  text << in.rdbuf();
  return parse_manifest(text.str(), path);
}

// ---- StreamReader ----

StreamReader::StreamReader(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) throw SessionError(path + ": cannot open: " + std::strerror(errno));
  struct stat info {};
  if (::fstat(fileno(file_), &info) != 0) {
    const std::string reason = std::strerror(errno);
    std::fclose(file_);
    throw SessionError(path + ": cannot stat: " + reason);
  }
  size_ = static_cast<std::uint64_t>(info.st_size);
  unsigned char header[kFileHeaderBytes];
  auto fail = [&](const std::string& reason) {
    std::fclose(file_);
    file_ = nullptr;
    throw SessionError(path + ": bad file header: " + reason);
  };
  if (size_ < kFileHeaderBytes || std::fread(header, 1, sizeof header, file_) != sizeof header) {
    fail("the file is shorter than its " + std::to_string(kFileHeaderBytes) + "-byte header");
  }
  if (std::memcmp(header, kFileMagic, sizeof kFileMagic) != 0) fail("not a session stream file");
  if (get_u32(header + 28) != crc32c(header, 28)) fail("header CRC mismatch");
  if (get_u16(header + 8) != kFormatVersion) {
    fail("format version " + std::to_string(get_u16(header + 8)) + ", this reader supports " +
         std::to_string(kFormatVersion));
  }
  if (get_u16(header + 10) != kFileHeaderBytes) fail("unexpected header size");
  const auto* name_begin = reinterpret_cast<const char*>(header + 12);
  const std::string name(name_begin, strnlen(name_begin, kStreamNameBytes));
  const std::optional<Stream> stream = parse_stream(name);
  if (!stream) fail("unknown stream name '" + name + "'");
  stream_ = *stream;
  offset_ = kFileHeaderBytes;
}

StreamReader::~StreamReader() {
  if (file_ != nullptr) std::fclose(file_);
}

ReadResult StreamReader::stop(ReadResult result, const std::string& reason) {
  final_ = result;
  problem_ = path_ + ": " + offset_text(offset_) + ": " + reason;
  return result;
}

ReadResult StreamReader::next(Record& out) {
  if (final_ != ReadResult::kRecord) return final_;
  const std::uint64_t left = size_ - offset_;
  if (left == 0) return final_ = ReadResult::kEnd;
  if (left < kRecordHeaderBytes) {
    return stop(ReadResult::kTornTail,
                "last record cut short (" + std::to_string(left) + " bytes of its header)");
  }
  unsigned char header[kRecordHeaderBytes];
  if (std::fread(header, 1, sizeof header, file_) != sizeof header) {
    return stop(ReadResult::kCorrupt, "read error");
  }
  if (get_u32(header) != kRecordSync) return stop(ReadResult::kCorrupt, "no sync word");
  if (get_u32(header + 20) != crc32c(header, 20)) {
    return stop(ReadResult::kCorrupt, "record header CRC mismatch");
  }
  const std::uint32_t length = get_u32(header + 4);
  if (length > kMaxPayloadBytes) {
    return stop(ReadResult::kCorrupt, "payload length " + std::to_string(length) + " over the " +
                                          std::to_string(kMaxPayloadBytes) + " limit");
  }
  const std::uint64_t record_bytes = kRecordHeaderBytes + length + kRecordTrailerBytes;
  if (left < record_bytes) {
    return stop(ReadResult::kTornTail, "last record cut short (" + std::to_string(left) + " of " +
                                           std::to_string(record_bytes) + " bytes)");
  }
  out.payload.resize(length);
  unsigned char trailer[kRecordTrailerBytes];
  if ((length > 0 && std::fread(out.payload.data(), 1, length, file_) != length) ||
      std::fread(trailer, 1, sizeof trailer, file_) != sizeof trailer) {
    return stop(ReadResult::kCorrupt, "read error");
  }
  if (get_u32(trailer) != crc32c(out.payload.data(), length)) {
    return stop(ReadResult::kCorrupt, "payload CRC mismatch");
  }
  out.offset = offset_;
  out.type = get_u16(header + 8);
  out.stamp_ns = static_cast<std::int64_t>(get_u64(header + 12));
  offset_ += record_bytes;
  return ReadResult::kRecord;
}

// ---- check ----

namespace {

void check_stream(const std::string& directory, Stream stream, const std::string& file,
                  const Manifest& manifest, SessionReport& report) {
  StreamReport s;
  s.name = to_string(stream);
  s.file = file;
  const std::string path = directory + "/" + file;
  try {
    StreamReader reader(path);
    s.file_bytes = reader.file_bytes();
    if (reader.stream() != stream) {
      s.error = path + ": holds stream '" + to_string(reader.stream()) + "', the manifest says '" +
                s.name + "'";
    }
    Record record;
    ReadResult result = ReadResult::kEnd;  // stays so when the stream is refused before reading
    while (s.error.empty() && (result = reader.next(record)) == ReadResult::kRecord) {
      const std::string where = path + ": " + offset_text(record.offset) + ": ";
      if (record.stamp_ns < manifest.start_runtime_ns) {
        s.error = where + "stamp " + std::to_string(record.stamp_ns) +
                  " ns is before the session's start " + std::to_string(manifest.start_runtime_ns) +
                  " ns";
      } else if (s.records > 0 && record.stamp_ns < s.last_stamp_ns) {
        s.error = where + "stamp " + std::to_string(record.stamp_ns) +
                  " ns is before the previous record's " + std::to_string(s.last_stamp_ns) + " ns";
      } else if (is_json_stream(stream) && !json::accept(record.payload)) {
        s.error = where + "payload is not valid JSON";
      } else if (stream == Stream::kCamera && record.payload.size() < kCameraHeaderBytes) {
        s.error = where + "camera payload shorter than its " + std::to_string(kCameraHeaderBytes) +
                  "-byte frame header";
      }
      if (!s.error.empty()) break;
      if (s.records == 0) s.first_stamp_ns = record.stamp_ns;
      s.last_stamp_ns = record.stamp_ns;
      ++s.records;
      if (stream == Stream::kEvents) {
        report.closed_cleanly = record.type == kRecorderEndType;
        if (record.type == kRecorderDropsType) {
          const json note = json::parse(record.payload, nullptr, false);
          if (note.is_object() && note.contains("dropped_since_last") &&
              note["dropped_since_last"].is_number_unsigned()) {
            report.records_dropped += note["dropped_since_last"].get<std::uint64_t>();
          }
        }
      }
    }
    if (s.error.empty() && result == ReadResult::kTornTail) {
      s.torn_tail = true;
      s.torn_offset = reader.offset();
      s.torn_bytes = reader.file_bytes() - reader.offset();
      if (stream == Stream::kEvents) report.closed_cleanly = false;
    } else if (s.error.empty() && result == ReadResult::kCorrupt) {
      s.error = reader.problem();
    }
  } catch (const SessionError& e) {
    s.error = e.what();
  }
  if (!s.error.empty()) report.errors.push_back(s.error);
  report.streams.push_back(std::move(s));
}

void check_can_log(const std::string& directory, const std::string& file, SessionReport& report) {
  CanLogReport& c = report.can_log;
  c.expected = true;
  c.file = file;
  const std::string path = directory + "/" + file;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    c.error = path + ": cannot open: " + std::strerror(errno);
    report.errors.push_back(c.error);
    return;
  }
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  std::size_t start = 0;
  std::size_t line_number = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    ++line_number;
    if (end == std::string::npos) {
      c.torn_tail = true;  // the logger died mid-line: accepted like a stream's torn tail
      break;
    }
    const std::string_view line(text.data() + start, end - start);
    start = end + 1;
    if (line.empty()) continue;
    try {
      // Every line candump writes is accepted (CAN FD, -x marks, drop notes), so a log
      // recorded beside the session by can-utils checks as well as the recorder's own.
      const hal::can::CanLogRecord entry = hal::can::parse_log_record(line, line_number, path);
      if (entry.kind != hal::can::CanLogLineKind::kFrame) continue;
      if (c.frames > 0 && entry.timestamp_ns < c.last_stamp_ns) {
        c.error = path + ":" + std::to_string(line_number) + ": stamp goes backwards";
        break;
      }
      if (c.frames == 0) c.first_stamp_ns = entry.timestamp_ns;
      c.last_stamp_ns = entry.timestamp_ns;
      ++c.frames;
    } catch (const hal::can::CanLogError& e) {
      c.error = e.what();
      break;
    }
  }
  struct stat info {};
  if (c.error.empty() && ::stat((path + ".time").c_str(), &info) != 0) {
    c.error = path + ".time: missing (the log's wall-clock offset)";
  }
  if (!c.error.empty()) report.errors.push_back(c.error);
}

double seconds_between(std::int64_t first_ns, std::int64_t last_ns) {
  return static_cast<double>(last_ns - first_ns) / 1e9;
}

}  // namespace

SessionReport check_session(const std::string& directory) {
  SessionReport report;
  report.directory = directory;
  try {
    report.manifest = read_manifest(directory);
  } catch (const SessionError& e) {
    report.errors.push_back(e.what());
    return report;
  }
  const Manifest& manifest = *report.manifest;
  for (const Stream stream : kAllStreams) {
    const auto it = manifest.stream_files.find(stream);
    if (it == manifest.stream_files.end()) {
      if (is_optional_stream(stream)) continue;  // written before the stream existed
      report.errors.push_back(directory + "/" + std::string(kManifestFile) +
                              ": field 'streams' lacks stream '" + to_string(stream) + "'");
      continue;
    }
    check_stream(directory, stream, it->second, manifest, report);
  }
  if (manifest.can_log) check_can_log(directory, *manifest.can_log, report);
  return report;
}

std::string format_report(const SessionReport& report) {
  std::ostringstream out;
  out << "session " << report.directory << "\n";
  if (report.manifest) {
    const Manifest& m = *report.manifest;
    out << "  manifest: format version " << m.format_version << ", software '" << m.software_version
        << "', model '" << m.model_hash << "', started " << m.start_wall_utc << " (runtime clock "
        << m.runtime_clock << ")\n";
  }
  char line[512];
  for (const StreamReport& s : report.streams) {
    std::snprintf(line, sizeof line, "  %-10s %8llu records  %10.3f s  %12llu bytes",
                  s.name.c_str(), static_cast<unsigned long long>(s.records),
                  s.records > 0 ? seconds_between(s.first_stamp_ns, s.last_stamp_ns) : 0.0,
                  static_cast<unsigned long long>(s.file_bytes));
    out << line;
    if (!s.error.empty()) {
      out << "  ERROR " << s.error;
    } else if (s.torn_tail) {
      out << "  last partial record lost (" << s.torn_bytes << " bytes at offset " << s.torn_offset
          << ")";
    } else {
      out << "  ok";
    }
    out << "\n";
  }
  if (report.can_log.expected) {
    const CanLogReport& c = report.can_log;
    std::snprintf(line, sizeof line, "  %-10s %8llu frames   %10.3f s", "can",
                  static_cast<unsigned long long>(c.frames),
                  c.frames > 0 ? seconds_between(c.first_stamp_ns, c.last_stamp_ns) : 0.0);
    out << line
        << (!c.error.empty() ? "  ERROR " + c.error
            : c.torn_tail    ? std::string("  last partial line lost")
                             : std::string("  ok"))
        << "\n";
  }
  if (report.manifest) {
    out << "  "
        << (report.closed_cleanly ? "closed cleanly" : "not closed (the recorder stopped early)")
        << "; records dropped by producers: " << report.records_dropped << "\n";
  }
  if (report.ok()) {
    out << "OK\n";
  } else {
    for (const std::string& error : report.errors) out << "error: " << error << "\n";
    out << "FAILED (" << report.errors.size() << " error" << (report.errors.size() == 1 ? "" : "s")
        << ")\n";
  }
  return out.str();
}

std::string report_json(const SessionReport& report) {
  json j;
  j["directory"] = report.directory;
  j["ok"] = report.ok();
  j["errors"] = report.errors;
  j["closed_cleanly"] = report.closed_cleanly;
  j["records_dropped"] = report.records_dropped;
  if (report.manifest) {
    j["format_version"] = report.manifest->format_version;
    j["software_version"] = report.manifest->software_version;
    j["model_hash"] = report.manifest->model_hash;
    j["start_wall_utc"] = report.manifest->start_wall_utc;
  }
  json streams = json::object();
  for (const StreamReport& s : report.streams) {
    json e;
    e["file"] = s.file;
    e["records"] = s.records;
    e["file_bytes"] = s.file_bytes;
    e["first_stamp_ns"] = s.first_stamp_ns;
    e["last_stamp_ns"] = s.last_stamp_ns;
    e["span_s"] = s.records > 0 ? seconds_between(s.first_stamp_ns, s.last_stamp_ns) : 0.0;
    e["torn_tail"] = s.torn_tail;
    if (s.torn_tail) {
      e["torn_offset"] = s.torn_offset;
      e["torn_bytes"] = s.torn_bytes;
    }
    e["error"] = s.error;
    streams[s.name] = e;
  }
  j["streams"] = streams;
  if (report.can_log.expected) {
    const CanLogReport& c = report.can_log;
    j["can_log"] = {
        {"file", c.file},
        {"frames", c.frames},
        {"span_s", c.frames > 0 ? seconds_between(c.first_stamp_ns, c.last_stamp_ns) : 0.0},
        {"torn_tail", c.torn_tail},
        {"error", c.error}};
  }
  return j.dump(2);
}

}  // namespace rhp::recording
