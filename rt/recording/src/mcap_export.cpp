#include "rhp/recording/mcap_export.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <sstream>

#include "rhp/hal/can/can_log_record.h"
#include "rhp/recording/format.h"
#include "rhp/recording/mcap_writer.h"
#include "rhp/recording/session_reader.h"

namespace rhp::recording {
namespace {

using json = nlohmann::json;

constexpr char kBase64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

// The channels' JSON schemas: foxglove.CompressedImage as Foxglove defines it (its jsonschema),
// the rhp ones describing the payloads of docs/session-format.md.
json typed(const char* type, const char* description = nullptr) {
  json j = {{"type", type}};
  if (description != nullptr) j["description"] = description;
  return j;
}

std::string compressed_image_schema() {
  json time = typed("object", "Timestamp of image");
  time["title"] = "time";
  time["properties"] = {{"sec", {{"type", "integer"}, {"minimum", 0}}},
                        {"nsec", {{"type", "integer"}, {"minimum", 0}, {"maximum", 999999999}}}};
  json data = typed("string", "Compressed image data");
  data["contentEncoding"] = "base64";
  json j;
  j["title"] = "foxglove.CompressedImage";
  j["description"] = "A compressed image";
  j["type"] = "object";
  j["properties"] = {{"timestamp", time},
                     {"frame_id", typed("string", "Frame of reference for the image")},
                     {"data", data},
                     {"format", typed("string", "Image format: jpeg")}};
  return j.dump(2);
}

std::string can_frame_schema() {
  json j;
  j["title"] = "rhp.CanFrame";
  j["description"] = "One frame of the session CAN log (can-utils format)";
  j["type"] = "object";
  j["properties"] = {
      {"iface", typed("string", "interface the frame was logged on")},
      {"id", typed("integer", "identifier without flag bits; error class bits of an error frame")},
      {"id_hex", typed("string")},
      {"extended", typed("boolean", "29-bit identifier")},
      {"rtr", typed("boolean", "remote frame")},
      {"error", typed("boolean", "error frame")},
      {"fd", typed("boolean", "CAN FD frame")},
      {"brs", typed("boolean", "CAN FD bit rate switch")},
      {"esi", typed("boolean", "CAN FD error state indicator")},
      {"len", typed("integer", "data bytes (the requested length of a remote frame)")},
      {"data",
       {{"type", "array"}, {"items", {{"type", "integer"}, {"minimum", 0}, {"maximum", 255}}}}},
      {"direction", typed("string", "rx or tx where the log marks it, else empty")}};
  return j.dump(2);
}

std::string stream_schema(Stream stream) {
  const std::string name = to_string(stream);
  json j;
  j["title"] = "rhp." + name;
  j["description"] = "The session's " + name +
                     " stream: each record's JSON payload as recorded (docs/session-format.md)";
  j["type"] = "object";
  return j.dump(2);
}

struct Pending {
  std::uint16_t channel = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0;
  std::uint64_t publish_time = 0;
  std::string data;
};

/// An MCAP timestamp from a stamp on the session's runtime (monotonic) clock: wall-clock ns since
/// the Unix epoch, through the manifest's offset measured at the session's start (so the times
/// never follow a wall-clock step made during the run). MCAP times are unsigned: a stamp before
/// the epoch (a virtual-time session with a meaningless offset) becomes 0.
std::uint64_t to_wall(std::int64_t runtime_ns, std::int64_t wall_minus_runtime_ns) {
  const std::int64_t wall = runtime_ns + wall_minus_runtime_ns;
  return wall < 0 ? 0 : static_cast<std::uint64_t>(wall);
}

/// One stream file's records as messages, in file (= stamp) order.
class StreamSource {
 public:
  StreamSource(const std::string& path, Stream stream, std::uint16_t channel,
               std::int64_t wall_offset_ns, const McapExportOptions& options,
               McapExportReport& report)
      : reader_(path),
        stream_(stream),
        channel_(channel),
        wall_offset_ns_(wall_offset_ns),
        options_(options),
        report_(report) {}

  bool next(Pending& out) {
    Record record;
    while (true) {
      const ReadResult result = reader_.next(record);
      if (result == ReadResult::kEnd) return false;
      if (result == ReadResult::kTornTail) {
        report_.losses.push_back(reader_.problem());
        return false;
      }
      if (result == ReadResult::kCorrupt) throw SessionError(reader_.problem());
      out.channel = channel_;
      out.log_time = to_wall(record.stamp_ns, wall_offset_ns_);
      out.publish_time = out.log_time;
      if (stream_ == Stream::kCamera) {
        if (camera_message(record, out)) return true;
        continue;
      }
      if (stream_ == Stream::kDds) {
        // The samples as published (CDR), on their topic's channel; the IDL record is the
        // channels' schema, written once ahead of them.
        const auto channel = dds_channels_.find(record.type);
        if (channel == dds_channels_.end()) continue;
        out.channel = channel->second;
        out.sequence = dds_sequences_[record.type]++;
        out.data = std::move(record.payload);
        return true;
      }
      if (!json::accept(record.payload)) {
        report_.warnings.push_back(reader_.path() + ": offset " + std::to_string(record.offset) +
                                   ": payload is not JSON; skipped");
        continue;
      }
      out.sequence = sequence_++;
      out.data = std::move(record.payload);
      return true;
    }
  }

 private:
  bool camera_message(const Record& record, Pending& out) {
    const std::string where = reader_.path() + ": offset " + std::to_string(record.offset);
    CameraFrameHeader header;
    if (!decode_camera_header(record.payload, header)) {
      report_.warnings.push_back(where + ": camera payload shorter than its header; skipped");
      return false;
    }
    const char* image = record.payload.data() + kCameraHeaderBytes;
    const std::size_t image_bytes = record.payload.size() - kCameraHeaderBytes;
    std::vector<unsigned char> reencoded;
    if (record.type == kCameraPngType) {
      const std::vector<unsigned char> png(image, image + image_bytes);
      const cv::Mat decoded = cv::imdecode(png, cv::IMREAD_COLOR);
      if (decoded.empty() || !cv::imencode(".jpg", decoded, reencoded,
                                           {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality})) {
        report_.warnings.push_back(where + ": PNG frame " + std::to_string(header.sequence) +
                                   " does not decode; skipped");
        return false;
      }
      image = reinterpret_cast<const char*>(reencoded.data());
    } else if (record.type != kCameraJpegType) {
      report_.warnings.push_back(where + ": unknown camera record type " +
                                 std::to_string(record.type) + "; skipped");
      return false;
    }
    const std::size_t bytes = reencoded.empty() ? image_bytes : reencoded.size();
    const std::uint64_t capture = to_wall(header.capture_ns, wall_offset_ns_);
    out.publish_time = capture;
    out.sequence = static_cast<std::uint32_t>(header.sequence);
    out.data.clear();
    out.data.reserve(128 + bytes * 4 / 3);
    out.data += "{\"timestamp\":{\"sec\":" + std::to_string(capture / 1'000'000'000) +
                ",\"nsec\":" + std::to_string(capture % 1'000'000'000) +
                "},\"frame_id\":\"camera\",\"format\":\"jpeg\",\"data\":\"";
    append_base64(image, bytes, out.data);
    out.data += "\"}";
    return true;
  }

 public:
  /// The dds stream: record type -> channel of its topic.
  void set_dds_channels(std::map<std::uint16_t, std::uint16_t> channels) {
    dds_channels_ = std::move(channels);
  }

 private:
  StreamReader reader_;
  Stream stream_;
  std::uint16_t channel_;
  std::map<std::uint16_t, std::uint16_t> dds_channels_;
  std::map<std::uint16_t, std::uint32_t> dds_sequences_;
  std::int64_t wall_offset_ns_;
  const McapExportOptions& options_;
  McapExportReport& report_;
  std::uint32_t sequence_ = 0;
};

/// The offset the CAN logger recorded beside its log ("wall_minus_monotonic_ns: N").
std::optional<std::int64_t> read_can_log_offset(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  constexpr std::string_view kKey = "wall_minus_monotonic_ns:";
  while (std::getline(in, line)) {
    if (line.rfind(kKey, 0) != 0) continue;
    try {
      std::size_t used = 0;
      const std::string value = line.substr(kKey.size());
      const long long offset = std::stoll(value, &used);
      if (value.find_first_not_of(" \t\r", used) != std::string::npos) return std::nullopt;
      return offset;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return std::nullopt;
}

/// The CAN log's frames as messages, in file order.
class CanSource {
 public:
  CanSource(const std::string& path, std::uint16_t channel, std::int64_t wall_offset_ns,
            McapExportReport& report)
      : path_(path), in_(path, std::ios::binary), channel_(channel), report_(report) {
    if (!in_) throw SessionError(path + ": cannot open the CAN log: " + std::strerror(errno));
    const std::optional<std::int64_t> logger_offset = read_can_log_offset(path + ".time");
    if (logger_offset) {
      // log stamp = runtime + logger offset, so wall = log stamp - logger offset + manifest's.
      shift_ns_ = wall_offset_ns - *logger_offset;
    } else {
      report_.warnings.push_back(path +
                                 ".time: missing or unreadable; the log's own (wall-clock) "
                                 "stamps are used as they are");
    }
  }

  bool next(Pending& out) {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_number_;
      if (in_.eof()) {
        report_.losses.push_back(path_ + ":" + std::to_string(line_number_) + ": last line (" +
                                 std::to_string(line.size()) +
                                 " bytes) has no newline: the logger stopped mid-line; lost");
        return false;
      }
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      hal::can::CanLogRecord record;
      try {
        record = hal::can::parse_log_record(line, line_number_, path_);
      } catch (const hal::can::CanLogError& e) {
        throw SessionError(e.what());
      }
      if (record.kind == hal::can::CanLogLineKind::kDropNote) {
        report_.warnings.push_back(path_ + ":" + std::to_string(line_number_) + ": " +
                                   record.iface + "'s socket dropped " +
                                   std::to_string(record.dropped_frames) + " frames");
        continue;
      }
      json j;
      j["iface"] = record.iface;
      j["id"] = record.id;
      char id_hex[16];
      std::snprintf(id_hex, sizeof id_hex, record.extended || record.error ? "%08X" : "%03X",
                    static_cast<unsigned>(record.id));
      j["id_hex"] = id_hex;
      j["extended"] = record.extended;
      j["rtr"] = record.rtr;
      j["error"] = record.error;
      j["fd"] = record.fd;
      j["brs"] = (record.fd_flags & hal::can::kCanFdBrs) != 0;
      j["esi"] = (record.fd_flags & hal::can::kCanFdEsi) != 0;
      j["len"] = record.len;
      json data = json::array();
      if (!record.rtr) {
        for (std::size_t i = 0; i < record.len; ++i) data.push_back(record.data[i]);
      }
      j["data"] = data;
      j["direction"] = record.direction == hal::can::CanLogDirection::kReceived      ? "rx"
                       : record.direction == hal::can::CanLogDirection::kTransmitted ? "tx"
                                                                                     : "";
      out.channel = channel_;
      out.sequence = sequence_++;
      out.log_time = to_wall(record.timestamp_ns, shift_ns_);
      out.publish_time = out.log_time;
      out.data = j.dump();
      return true;
    }
    if (in_.bad()) throw SessionError(path_ + ": read error");
    return false;
  }

 private:
  std::string path_;
  std::ifstream in_;
  std::uint16_t channel_;
  McapExportReport& report_;
  std::int64_t shift_ns_ = 0;
  std::size_t line_number_ = 0;
  std::uint32_t sequence_ = 0;
};

/// True if the events stream's last record is the recorder's end record.
bool closed_cleanly(const std::string& events_path) {
  try {
    StreamReader reader(events_path);
    Record record;
    std::uint16_t last_type = 0;
    while (reader.next(record) == ReadResult::kRecord) last_type = record.type;
    return last_type == kRecorderEndType;
  } catch (const SessionError&) {
    return false;
  }
}

/// The dds stream's IDL (its type 1 record; "" if none) and the sample types it holds, in
/// order of first appearance. Damage is left to the export's own pass, which names it.
std::pair<std::string, std::vector<std::uint16_t>> scan_dds_stream(const std::string& path) {
  std::pair<std::string, std::vector<std::uint16_t>> out;
  StreamReader reader(path);
  Record record;
  while (reader.next(record) == ReadResult::kRecord) {
    if (record.type == kDdsIdlType) {
      if (out.first.empty()) out.first = record.payload;
    } else if (dds_record_topic(record.type) &&
               std::find(out.second.begin(), out.second.end(), record.type) == out.second.end()) {
      out.second.push_back(record.type);
    }
  }
  return out;
}

McapExportReport write_session(const std::string& directory, const std::string& temporary,
                               const std::string& output, const McapExportOptions& options) {
  const Manifest manifest = read_manifest(directory);
  McapExportReport report;
  report.output = output;
  McapWriter writer(temporary, "rhp session export", options.chunk_bytes);
  // Where the session came from, for the reader of the file alone (Foxglove shows metadata).
  writer.write_metadata("rhp.session",
                        {{"format_version", std::to_string(manifest.format_version)},
                         {"software_version", manifest.software_version},
                         {"model_hash", manifest.model_hash},
                         {"runtime_clock", manifest.runtime_clock},
                         {"start_runtime_ns", std::to_string(manifest.start_runtime_ns)},
                         {"wall_minus_runtime_ns", std::to_string(manifest.wall_minus_runtime_ns)},
                         {"start_wall_utc", manifest.start_wall_utc}});

  // One source per stream; the merge below takes the earliest head each time.
  struct Head {
    std::function<bool(Pending&)> next;
    std::optional<Pending> pending;
  };
  std::vector<std::unique_ptr<StreamSource>> streams;
  std::unique_ptr<CanSource> can;
  std::vector<Head> heads;
  const std::uint16_t image_schema =
      writer.add_schema("foxglove.CompressedImage", "jsonschema", compressed_image_schema());
  for (const Stream stream : kAllStreams) {
    const auto listed = manifest.stream_files.find(stream);
    if (listed == manifest.stream_files.end()) continue;  // an optional stream, not recorded
    const std::string file = listed->second;
    std::uint16_t channel = 0;
    const std::map<std::string, std::string> metadata = {{"source", file}};
    std::map<std::uint16_t, std::uint16_t> dds_channels;
    if (stream == Stream::kDds) {
      // DDS samples: CDR with their IDL ("omgidl"), one channel per topic that was published.
      const auto [idl, types] = scan_dds_stream(directory + "/" + file);
      if (!types.empty() && idl.empty()) {
        report.warnings.push_back(directory + "/" + file +
                                  ": DDS samples without their IDL record; not exported");
        continue;
      }
      for (const std::uint16_t type : types) {
        const DdsRecordTopic topic = *dds_record_topic(type);
        const std::uint16_t schema = writer.add_schema(topic.idl_type, "omgidl", idl);
        dds_channels[type] = writer.add_channel(schema, std::string("/dds/") + topic.topic, "cdr",
                                                {{"source", file}, {"dds_topic", topic.topic}});
      }
      if (dds_channels.empty()) continue;
    } else if (stream == Stream::kCamera) {
      channel = writer.add_channel(image_schema, "/camera", "json", metadata);
    } else {
      const std::uint16_t schema = writer.add_schema(std::string("rhp.") + to_string(stream),
                                                     "jsonschema", stream_schema(stream));
      channel = writer.add_channel(schema, std::string("/") + to_string(stream), "json", metadata);
    }
    streams.push_back(std::make_unique<StreamSource>(
        directory + "/" + file, stream, channel, manifest.wall_minus_runtime_ns, options, report));
    if (stream == Stream::kDds) streams.back()->set_dds_channels(std::move(dds_channels));
    StreamSource* source = streams.back().get();
    heads.push_back({[source](Pending& p) { return source->next(p); }, std::nullopt});
  }
  if (manifest.can_log) {
    const std::uint16_t schema =
        writer.add_schema("rhp.CanFrame", "jsonschema", can_frame_schema());
    const std::uint16_t channel =
        writer.add_channel(schema, "/can", "json", {{"source", *manifest.can_log}});
    can = std::make_unique<CanSource>(directory + "/" + *manifest.can_log, channel,
                                      manifest.wall_minus_runtime_ns, report);
    CanSource* source = can.get();
    heads.push_back({[source](Pending& p) { return source->next(p); }, std::nullopt});
  }
  auto advance = [](Head& head) {
    Pending p;
    if (head.next(p)) {
      head.pending = std::move(p);
    } else {
      head.pending.reset();
    }
  };
  for (Head& head : heads) advance(head);
  while (true) {
    Head* earliest = nullptr;
    for (Head& head : heads) {
      if (head.pending &&
          (earliest == nullptr || head.pending->log_time < earliest->pending->log_time)) {
        earliest = &head;
      }
    }
    if (earliest == nullptr) break;
    const Pending& p = *earliest->pending;
    writer.write_message(p.channel, p.sequence, p.log_time, p.publish_time, p.data);
    advance(*earliest);
  }
  writer.close();

  if (!closed_cleanly(directory + "/" + manifest.stream_files.at(Stream::kEvents))) {
    report.warnings.push_back(directory +
                              ": the session was not closed cleanly (no recorder end record)");
  }
  report.messages = writer.message_count();
  report.chunks = writer.chunk_count();
  report.bytes = writer.bytes_written();
  for (std::uint16_t id = 0; id < writer.channel_count(); ++id) {
    report.channels.push_back({writer.channel_topic(id), writer.channel_message_count(id)});
  }
  return report;
}

}  // namespace

void append_base64(const void* data, std::size_t size, std::string& out) {
  const auto* p = static_cast<const unsigned char*>(data);
  std::size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const std::uint32_t v = (std::uint32_t{p[i]} << 16) | (std::uint32_t{p[i + 1]} << 8) | p[i + 2];
    out += kBase64[(v >> 18) & 63];
    out += kBase64[(v >> 12) & 63];
    out += kBase64[(v >> 6) & 63];
    out += kBase64[v & 63];
  }
  if (i + 1 == size) {
    const std::uint32_t v = std::uint32_t{p[i]} << 16;
    out += kBase64[(v >> 18) & 63];
    out += kBase64[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == size) {
    const std::uint32_t v = (std::uint32_t{p[i]} << 16) | (std::uint32_t{p[i + 1]} << 8);
    out += kBase64[(v >> 18) & 63];
    out += kBase64[(v >> 12) & 63];
    out += kBase64[(v >> 6) & 63];
    out += '=';
  }
}

McapExportReport export_mcap(const std::string& directory, const std::string& output,
                             const McapExportOptions& options) {
  if (options.jpeg_quality < 1 || options.jpeg_quality > 100) {
    throw SessionError("JPEG quality " + std::to_string(options.jpeg_quality) +
                       " is outside 1..100");
  }
  const std::string temporary = output + ".tmp";
  McapExportReport report;
  try {
    report = write_session(directory, temporary, output, options);
  } catch (...) {
    std::remove(temporary.c_str());
    throw;
  }
  if (std::rename(temporary.c_str(), output.c_str()) != 0) {
    std::remove(temporary.c_str());
    throw SessionError(output + ": cannot rename the finished export into place");
  }
  return report;
}

std::string format_export_report(const McapExportReport& report) {
  std::ostringstream out;
  out << "wrote " << report.messages << " messages in " << report.chunks << " chunks ("
      << report.bytes << " bytes) to " << report.output << "\n";
  for (const McapChannelCount& c : report.channels) {
    out << "  " << c.topic << ": " << c.messages << " messages\n";
  }
  for (const std::string& loss : report.losses) out << "lost: " << loss << "\n";
  for (const std::string& warning : report.warnings) out << "warning: " << warning << "\n";
  return out.str();
}

}  // namespace rhp::recording
