// `rhp session export --mcap`: a session recorded with the real SessionRecorder and CanLogger is
// exported, then read back by a reader written here from the MCAP specification alone (it
// shares no code with the writer: its own CRC-32, its own parsing). It checks the magic, every
// record's length framing, every CRC, that the summary's chunk indexes point at chunks whose
// message indexes list every message, and the statistics against what was recorded.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhp/hal/can/can_log.h"
#include "rhp/lockfree/clock.h"
#include "rhp/recording/format.h"
#include "rhp/recording/mcap_export.h"
#include "rhp/recording/session_reader.h"
#include "rhp/recording/session_recorder.h"
#include "session_test_support.h"

namespace {

using namespace rhp::recording;
using rhp::lockfree::ManualClock;
using rhp::recording::testing::read_bytes;
using rhp::recording::testing::TempSessionDir;
using rhp::recording::testing::write_bytes;

// ---- An independent MCAP reader (https://mcap.dev/spec) ----

/// CRC-32 (IEEE), bit by bit: deliberately not the writer's table-driven one.
std::uint32_t reference_crc32(const std::string& bytes, std::size_t begin, std::size_t end) {
  std::uint32_t crc = 0xFFFFFFFFU;
  for (std::size_t i = begin; i < end; ++i) {
    crc ^= static_cast<unsigned char>(bytes[i]);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320U & (0U - (crc & 1U)));
  }
  return ~crc;
}

struct Malformed : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Little-endian fields of one record's content; reading past its end is malformed.
class Fields {
 public:
  Fields(const std::string& bytes, std::size_t begin, std::size_t end)
      : bytes_(bytes), pos_(begin), end_(end) {}
  std::uint64_t uint(int width) {
    need(static_cast<std::size_t>(width));
    std::uint64_t v = 0;
    for (int i = width - 1; i >= 0; --i) {
      v = (v << 8) | static_cast<unsigned char>(bytes_[pos_ + static_cast<std::size_t>(i)]);
    }
    pos_ += static_cast<std::size_t>(width);
    return v;
  }
  std::string string() { return take(static_cast<std::size_t>(uint(4))); }
  std::string take(std::size_t n) {
    need(n);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }
  [[nodiscard]] std::size_t left() const { return end_ - pos_; }

 private:
  void need(std::size_t n) const {
    if (n > end_ - pos_) throw Malformed("field runs past its record at " + std::to_string(pos_));
  }
  const std::string& bytes_;
  std::size_t pos_;
  std::size_t end_;
};

struct RecordSpan {
  std::uint8_t opcode = 0;
  std::size_t offset = 0;  ///< of the opcode
  std::size_t content = 0;
  std::size_t end = 0;  ///< one past the content
};

/// Splits bytes[begin, end) into records, checking every length prefix.
std::vector<RecordSpan> split_records(const std::string& bytes, std::size_t begin,
                                      std::size_t end) {
  std::vector<RecordSpan> records;
  std::size_t pos = begin;
  while (pos < end) {
    if (end - pos < 9) throw Malformed("record prefix cut short at " + std::to_string(pos));
    Fields prefix(bytes, pos + 1, pos + 9);
    const std::uint64_t length = prefix.uint(8);
    if (length > end - pos - 9)
      throw Malformed("record length past its end at " + std::to_string(pos));
    RecordSpan r;
    r.opcode = static_cast<std::uint8_t>(bytes[pos]);
    r.offset = pos;
    r.content = pos + 9;
    r.end = pos + 9 + static_cast<std::size_t>(length);
    records.push_back(r);
    pos = r.end;
  }
  return records;
}

struct ReadMessage {
  std::uint16_t channel = 0;
  std::uint64_t log_time = 0;
  std::uint64_t publish_time = 0;
  std::string data;
};

struct McapContents {
  std::map<std::string, std::map<std::string, std::string>> metadata;  ///< by record name
  std::map<std::uint16_t, std::string> topics;
  std::map<std::uint16_t, std::string> message_encodings;  ///< by channel
  /// By channel: its schema's name, encoding and data.
  std::map<std::uint16_t, std::array<std::string, 3>> channel_schemas;
  std::map<std::string, std::uint64_t> messages_per_topic;
  std::vector<ReadMessage> messages;  ///< in file order
};

/// Reads and verifies a whole file; throws Malformed naming the first problem.
McapContents verify_mcap(const std::string& bytes) {
  static const std::string kMagic("\x89MCAP0\r\n", 8);
  if (bytes.size() < 16 + 9 + 20) throw Malformed("shorter than magic + footer + magic");
  if (bytes.compare(0, 8, kMagic) != 0) throw Malformed("leading magic");
  if (bytes.compare(bytes.size() - 8, 8, kMagic) != 0) throw Malformed("trailing magic");
  const std::vector<RecordSpan> records = split_records(bytes, 8, bytes.size() - 8);
  if (records.empty() || records.front().opcode != 0x01) throw Malformed("no Header first");
  const RecordSpan& footer = records.back();
  if (footer.opcode != 0x02 || footer.end - footer.content != 20) throw Malformed("footer");
  Fields f(bytes, footer.content, footer.end);
  const std::uint64_t summary_start = f.uint(8);
  const std::uint64_t summary_offset_start = f.uint(8);
  const auto summary_crc = static_cast<std::uint32_t>(f.uint(4));
  if (summary_start == 0) throw Malformed("no summary");
  if (reference_crc32(bytes, summary_start, footer.content + 16) != summary_crc) {
    throw Malformed("summary CRC");
  }

  McapContents contents;
  std::set<std::uint16_t> schemas_seen;
  std::map<std::uint16_t, std::array<std::string, 3>> schema_records;  ///< name, encoding, data
  std::set<std::uint16_t> channels_seen;
  // Per chunk: offset -> (channel -> {(log_time, offset in records)}), and its time range.
  struct ChunkFacts {
    std::size_t length = 0;
    std::uint64_t start = 0, end = 0, records_size = 0;
    std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> messages;
    std::map<std::uint16_t, std::size_t> index_offsets;
    std::size_t index_length = 0;
  };
  std::map<std::size_t, ChunkFacts> chunks;
  std::map<std::size_t, std::pair<std::size_t, std::string>> metadata_records;  // length, name
  std::map<std::uint16_t, std::uint64_t> per_channel;
  std::size_t i = 1;
  bool data_end = false;
  std::uint64_t previous_log_time = 0;
  for (; i + 1 < records.size() && !data_end; ++i) {
    const RecordSpan& r = records[i];
    Fields c(bytes, r.content, r.end);
    if (r.opcode == 0x0F) {
      if (reference_crc32(bytes, 0, r.offset) != static_cast<std::uint32_t>(c.uint(4))) {
        throw Malformed("data section CRC");
      }
      if (r.end != summary_start) throw Malformed("summary does not follow DataEnd");
      data_end = true;
      continue;
    }
    if (r.opcode == 0x0C) {
      const std::string name = c.string();
      const std::uint64_t map_bytes = c.uint(4);
      if (map_bytes != c.left()) throw Malformed("metadata map length");
      auto& values = contents.metadata[name];
      while (c.left() > 0) {
        const std::string key = c.string();
        values[key] = c.string();
      }
      metadata_records[r.offset] = {r.end - r.offset, name};
      continue;
    }
    if (r.opcode == 0x06) {
      ChunkFacts facts;
      facts.length = r.end - r.offset;
      facts.start = c.uint(8);
      facts.end = c.uint(8);
      facts.records_size = c.uint(8);
      const auto crc = static_cast<std::uint32_t>(c.uint(4));
      if (!c.string().empty()) throw Malformed("compressed chunk");
      const std::uint64_t size = c.uint(8);
      if (size != facts.records_size || size != c.left()) throw Malformed("chunk records size");
      const std::size_t records_begin = c.pos();
      if (reference_crc32(bytes, records_begin, r.end) != crc) throw Malformed("chunk CRC");
      for (const RecordSpan& inner : split_records(bytes, records_begin, r.end)) {
        Fields m(bytes, inner.content, inner.end);
        if (inner.opcode == 0x03) {
          const auto id = static_cast<std::uint16_t>(m.uint(2));
          schemas_seen.insert(id);
          std::string name = m.string();
          std::string encoding = m.string();
          schema_records[id] = {std::move(name), std::move(encoding), m.string()};
        }
        if (inner.opcode == 0x04) {
          const auto id = static_cast<std::uint16_t>(m.uint(2));
          const auto schema = static_cast<std::uint16_t>(m.uint(2));
          if (schema != 0 && schemas_seen.count(schema) == 0) throw Malformed("schema unseen");
          channels_seen.insert(id);
          contents.topics[id] = m.string();
          contents.message_encodings[id] = m.string();
          if (schema != 0) contents.channel_schemas[id] = schema_records[schema];
        }
        if (inner.opcode != 0x05) continue;
        ReadMessage message;
        message.channel = static_cast<std::uint16_t>(m.uint(2));
        (void)m.uint(4);
        message.log_time = m.uint(8);
        message.publish_time = m.uint(8);
        message.data = m.take(m.left());
        if (channels_seen.count(message.channel) == 0) throw Malformed("channel unseen");
        if (message.log_time < facts.start || message.log_time > facts.end) {
          throw Malformed("message outside its chunk's time range");
        }
        if (message.log_time < previous_log_time) throw Malformed("log_time goes backwards");
        previous_log_time = message.log_time;
        facts.messages[message.channel].emplace_back(message.log_time,
                                                     inner.offset - records_begin);
        ++per_channel[message.channel];
        ++contents.messages_per_topic[contents.topics[message.channel]];
        contents.messages.push_back(std::move(message));
      }
      // The message indexes that follow: one per channel, listing exactly its messages.
      std::size_t j = i + 1;
      while (j < records.size() && records[j].opcode == 0x07) {
        Fields m(bytes, records[j].content, records[j].end);
        const auto channel = static_cast<std::uint16_t>(m.uint(2));
        const std::uint64_t array_bytes = m.uint(4);
        if (array_bytes % 16 != 0 || array_bytes != m.left()) throw Malformed("index array");
        std::vector<std::pair<std::uint64_t, std::uint64_t>> entries;
        while (m.left() > 0) {
          const std::uint64_t t = m.uint(8);
          entries.emplace_back(t, m.uint(8));
        }
        if (entries != facts.messages[channel]) throw Malformed("message index differs");
        facts.index_offsets[channel] = records[j].offset;
        facts.index_length += records[j].end - records[j].offset;
        ++j;
      }
      if (facts.index_offsets.size() != facts.messages.size()) {
        throw Malformed("a channel of the chunk has no message index");
      }
      chunks[r.offset] = std::move(facts);
      i = j - 1;
    }
  }
  if (!data_end) throw Malformed("no DataEnd");

  // The summary: grouped by opcode, then the summary offsets, then the footer.
  std::size_t chunk_indexes = 0;
  std::size_t metadata_indexes = 0;
  std::map<std::uint8_t, std::pair<std::size_t, std::size_t>> groups;  // opcode -> start, length
  bool statistics = false;
  std::map<std::uint16_t, std::string> summary_channels;
  std::set<std::uint16_t> summary_schemas;
  for (; i + 1 < records.size(); ++i) {
    const RecordSpan& r = records[i];
    Fields c(bytes, r.content, r.end);
    if (r.offset >= summary_offset_start) {
      if (r.opcode != 0x0E) throw Malformed("not a summary offset after summary_offset_start");
      const auto opcode = static_cast<std::uint8_t>(c.uint(1));
      const std::uint64_t start = c.uint(8);
      const std::uint64_t length = c.uint(8);
      if (groups.count(opcode) == 0 || groups[opcode].first != start ||
          groups[opcode].second != length) {
        throw Malformed("summary offset of group " + std::to_string(opcode));
      }
      groups.erase(opcode);
      continue;
    }
    auto& group = groups[r.opcode];
    if (group.second == 0) group.first = r.offset;
    if (group.first + group.second != r.offset) throw Malformed("summary not grouped by opcode");
    group.second += r.end - r.offset;
    if (r.opcode == 0x03) {
      summary_schemas.insert(static_cast<std::uint16_t>(c.uint(2)));
    } else if (r.opcode == 0x04) {
      const auto id = static_cast<std::uint16_t>(c.uint(2));
      const auto schema = static_cast<std::uint16_t>(c.uint(2));
      if (schema != 0 && summary_schemas.count(schema) == 0) throw Malformed("summary schema");
      summary_channels[id] = c.string();
    } else if (r.opcode == 0x08) {
      ++chunk_indexes;
      const std::uint64_t start = c.uint(8);
      const std::uint64_t end = c.uint(8);
      const std::uint64_t offset = c.uint(8);
      const std::uint64_t length = c.uint(8);
      const auto it = chunks.find(offset);
      if (it == chunks.end()) throw Malformed("chunk index points at no chunk");
      const ChunkFacts& facts = it->second;
      if (length != facts.length || start != facts.start || end != facts.end) {
        throw Malformed("chunk index disagrees with its chunk");
      }
      const std::uint64_t map_bytes = c.uint(4);
      std::map<std::uint16_t, std::size_t> offsets;
      for (std::uint64_t k = 0; k < map_bytes / 10; ++k) {
        const auto channel = static_cast<std::uint16_t>(c.uint(2));
        offsets[channel] = c.uint(8);
      }
      if (offsets != facts.index_offsets) throw Malformed("message index offsets");
      if (c.uint(8) != facts.index_length) throw Malformed("message index length");
      if (!c.string().empty()) throw Malformed("chunk index compression");
      if (c.uint(8) != facts.records_size || c.uint(8) != facts.records_size) {
        throw Malformed("chunk index sizes");
      }
    } else if (r.opcode == 0x0D) {
      const std::uint64_t offset = c.uint(8);
      const std::uint64_t length = c.uint(8);
      const auto it = metadata_records.find(offset);
      if (it == metadata_records.end() || it->second.first != length ||
          it->second.second != c.string()) {
        throw Malformed("metadata index disagrees with its record");
      }
      ++metadata_indexes;
    } else if (r.opcode == 0x0B) {
      statistics = true;
      if (c.uint(8) != contents.messages.size()) throw Malformed("statistics message count");
      if (c.uint(2) != summary_schemas.size()) throw Malformed("statistics schema count");
      if (c.uint(4) != summary_channels.size()) throw Malformed("statistics channel count");
      (void)c.uint(4);  // attachments
      if (c.uint(4) != metadata_records.size()) throw Malformed("statistics metadata count");
      if (c.uint(4) != chunks.size()) throw Malformed("statistics chunk count");
      const std::uint64_t start = c.uint(8);
      const std::uint64_t end = c.uint(8);
      if (!contents.messages.empty() && (start != contents.messages.front().log_time ||
                                         end != contents.messages.back().log_time)) {
        throw Malformed("statistics time range");
      }
      const std::uint64_t map_bytes = c.uint(4);
      std::map<std::uint16_t, std::uint64_t> counts;
      for (std::uint64_t k = 0; k < map_bytes / 10; ++k) {
        const auto channel = static_cast<std::uint16_t>(c.uint(2));
        counts[channel] = c.uint(8);
      }
      for (auto it = counts.begin(); it != counts.end();) {
        it = it->second == 0 ? counts.erase(it) : std::next(it);
      }
      if (counts != per_channel) throw Malformed("statistics per-channel counts");
    }
  }
  if (!groups.empty()) throw Malformed("a summary group has no summary offset");
  if (chunk_indexes != chunks.size()) throw Malformed("chunks without a chunk index");
  if (!statistics) throw Malformed("no statistics");
  if (metadata_indexes != metadata_records.size()) throw Malformed("metadata without an index");
  for (const auto& [id, topic] : contents.topics) {
    if (summary_channels.count(id) == 0 || summary_channels[id] != topic) {
      throw Malformed("channel " + std::to_string(id) + " differs in the summary");
    }
  }
  return contents;
}

std::string base64_decode(const std::string& text) {
  static const std::string kAlphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::uint32_t bits = 0;
  int count = 0;
  for (const char c : text) {
    if (c == '=') break;
    bits = (bits << 6) | static_cast<std::uint32_t>(kAlphabet.find(c));
    count += 6;
    if (count >= 8) {
      count -= 8;
      out += static_cast<char>((bits >> count) & 0xFF);
    }
  }
  return out;
}

// ---- A session to export ----

constexpr std::int64_t kStartNs = 7 * rhp::lockfree::kNsPerSecond;

constexpr const char* kTestIdl = "module rhp_dds { struct Health { long x; }; };";

struct RecordedCounts {
  std::map<std::string, std::uint64_t> per_topic;
  std::string jpeg;  ///< the first frame's bytes
};

std::string test_jpeg(int shade) {
  cv::Mat image(24, 32, CV_8UC3, cv::Scalar(shade, 255 - shade, 40));
  std::vector<unsigned char> encoded;
  EXPECT_TRUE(cv::imencode(".jpg", image, encoded));
  return std::string(encoded.begin(), encoded.end());
}

/// Records camera frames (JPEG and one PNG), CAN frames, decisions, telemetry and an event, on
/// virtual time, with the real recorder and CAN logger; returns what each stream holds.
RecordedCounts record_session(const TempSessionDir& dir, ManualClock& clock) {
  RecordedCounts counts;
  RecorderOptions o;
  o.directory = dir.path();
  o.info.config_text = "arm: {}\n";
  o.info.software_version = "test";
  o.info.can_log = true;
  o.flush_period_ms = 5;
  o.clock = &clock;
  SessionRecorder recorder(o);
  rhp::hal::can::CanLogger logger(recorder.can_log_path(), 5, clock);
  rhp::hal::can::CanLogger::Channel& can = logger.add_channel("loop:vcan0");
  SessionRecorder::Producer& camera = recorder.add_producer({"camera", 16384, 16});
  SessionRecorder::Producer& control = recorder.add_producer({"control", 512, 256});
  counts.jpeg = test_jpeg(0);
  for (int i = 0; i < 6; ++i) {
    const CameraFrameHeader header{static_cast<std::uint64_t>(100 + i), clock.now_ns() - 2'000'000,
                                   32, 24};
    if (i == 5) {
      cv::Mat image(24, 32, CV_8UC3, cv::Scalar(10, 20, 30));
      std::vector<unsigned char> png;
      EXPECT_TRUE(cv::imencode(".png", image, png));
      EXPECT_TRUE(
          camera.try_record_camera(kCameraPngType, header, std::string(png.begin(), png.end())));
    } else {
      EXPECT_TRUE(camera.try_record_camera(kCameraJpegType, header,
                                           i == 0 ? counts.jpeg : test_jpeg(i * 30)));
    }
    for (int k = 0; k < 4; ++k) {
      EXPECT_TRUE(can.push(rhp::hal::can::make_frame(0x181 + k, {static_cast<std::uint8_t>(i)})));
      EXPECT_TRUE(control.try_record(Stream::kTelemetry, kTelemetryCycleType,
                                     "{\"cycle\":" + std::to_string(i * 4 + k) + "}"));
      clock.advance(4'000'000);
    }
    EXPECT_TRUE(control.try_record(Stream::kDecision, kDecisionType,
                                   "{\"request_id\":" + std::to_string(i) + "}"));
  }
  EXPECT_TRUE(control.try_record(Stream::kEvents, kEventType, "{\"kind\":\"hold\"}"));
  // DDS: the IDL once, then samples (CDR bytes; their content is the exporter's to carry, not
  // to read).
  EXPECT_TRUE(control.try_record(Stream::kDds, kDdsIdlType, kTestIdl));
  EXPECT_TRUE(control.try_record(Stream::kDds, kDdsHealthType, std::string("\0\1\0\0\7\0\0\0", 8)));
  clock.advance(1'000'000);
  EXPECT_TRUE(
      control.try_record(Stream::kDds, kDdsHealthType, std::string("\0\1\0\0\x09\0\0\0", 8)));
  EXPECT_TRUE(control.try_record(Stream::kDds, kDdsSceneStateType, std::string("\0\1\0\0", 4)));
  logger.flush();
  recorder.stop();
  EXPECT_TRUE(recorder.status().ok) << recorder.status().error;
  for (const Stream stream : kAllStreams) {
    StreamReader reader(dir.file(stream_file_name(stream)));
    Record record;
    std::uint64_t n = 0;
    while (reader.next(record) == ReadResult::kRecord) {
      if (stream != Stream::kDds) {
        ++n;
      } else if (const auto topic = dds_record_topic(record.type)) {
        ++counts.per_topic[std::string("/dds/") + topic->topic];  // a channel per topic
      }
    }
    if (stream != Stream::kDds) counts.per_topic[std::string("/") + to_string(stream)] = n;
  }
  counts.per_topic["/can"] = logger.lines_written();
  return counts;
}

std::map<std::string, std::uint64_t> nonzero(const std::map<std::string, std::uint64_t>& m) {
  std::map<std::string, std::uint64_t> out;
  for (const auto& [k, v] : m) {
    if (v > 0) out[k] = v;
  }
  return out;
}

TEST(McapExport, AnIndependentReaderFindsEveryRecordedMessage) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  const RecordedCounts recorded = record_session(dir, clock);
  EXPECT_EQ(recorded.per_topic.at("/camera"), 6U);
  EXPECT_EQ(recorded.per_topic.at("/can"), 24U);
  EXPECT_EQ(recorded.per_topic.at("/events"), 2U);  // hold + the recorder's end record

  const std::string output = dir.path() + "/../session.mcap";
  McapExportOptions options;
  options.chunk_bytes = 4096;  // several chunks
  const McapExportReport report = export_mcap(dir.path(), output, options);
  EXPECT_TRUE(report.losses.empty());
  EXPECT_TRUE(report.warnings.empty()) << format_export_report(report);
  EXPECT_GT(report.chunks, 2U);

  const std::string bytes = read_bytes(output);
  McapContents contents;
  ASSERT_NO_THROW(contents = verify_mcap(bytes));
  EXPECT_EQ(nonzero(contents.messages_per_topic), nonzero(recorded.per_topic));
  for (const McapChannelCount& c : report.channels) {
    EXPECT_EQ(c.messages, recorded.per_topic.at(c.topic)) << c.topic;
  }

  // DDS samples: CDR as recorded, on a channel per topic, the IDL as their omgidl schema.
  EXPECT_EQ(recorded.per_topic.at("/dds/Health"), 2U);
  EXPECT_EQ(recorded.per_topic.at("/dds/SceneState"), 1U);
  std::vector<std::string> health;
  for (const ReadMessage& m : contents.messages) {
    const std::string& topic = contents.topics[m.channel];
    if (topic.rfind("/dds/", 0) != 0) continue;
    EXPECT_EQ(contents.message_encodings[m.channel], "cdr") << topic;
    const auto& schema = contents.channel_schemas[m.channel];
    EXPECT_EQ(schema[1], "omgidl") << topic;
    EXPECT_EQ(schema[2], kTestIdl) << topic;
    EXPECT_EQ(schema[0], "rhp_dds::" + topic.substr(5)) << topic;
    if (topic == "/dds/Health") health.push_back(m.data);
  }
  ASSERT_EQ(health.size(), 2U);
  EXPECT_EQ(health[0], std::string("\0\1\0\0\7\0\0\0", 8));
  EXPECT_EQ(health[1], std::string("\0\1\0\0\x09\0\0\0", 8));

  // Times are wall-clock ns: the runtime stamp plus the manifest's offset.
  const Manifest manifest = read_manifest(dir.path());
  EXPECT_EQ(contents.metadata["rhp.session"]["software_version"], "test");
  EXPECT_EQ(contents.metadata["rhp.session"]["wall_minus_runtime_ns"],
            std::to_string(manifest.wall_minus_runtime_ns));
  StreamReader telemetry(dir.file("telemetry.rec"));
  Record first;
  ASSERT_EQ(telemetry.next(first), ReadResult::kRecord);
  bool found = false;
  for (const ReadMessage& m : contents.messages) {
    if (contents.topics[m.channel] != "/telemetry") continue;
    EXPECT_EQ(m.log_time,
              static_cast<std::uint64_t>(first.stamp_ns + manifest.wall_minus_runtime_ns));
    EXPECT_EQ(m.data, first.payload);
    found = true;
    break;
  }
  EXPECT_TRUE(found);

  // The first camera frame: a foxglove.CompressedImage with the recorded JPEG in base64, and
  // every frame (the PNG one re-encoded) decodes as JPEG.
  bool first_frame = true;
  for (const ReadMessage& m : contents.messages) {
    if (contents.topics[m.channel] != "/camera") continue;
    const nlohmann::json image = nlohmann::json::parse(m.data);
    EXPECT_EQ(image.at("format"), "jpeg");
    const std::string jpeg = base64_decode(image.at("data").get<std::string>());
    if (first_frame) {
      EXPECT_EQ(jpeg, recorded.jpeg);
    }
    first_frame = false;
    const std::vector<unsigned char> buffer(jpeg.begin(), jpeg.end());
    EXPECT_FALSE(cv::imdecode(buffer, cv::IMREAD_COLOR).empty());
    const std::uint64_t stamp =
        image.at("timestamp").at("sec").get<std::uint64_t>() * 1'000'000'000ULL +
        image.at("timestamp").at("nsec").get<std::uint64_t>();
    EXPECT_EQ(stamp, m.publish_time);
  }
  // A CAN frame lands on the session's time base, within the two offsets' measurement error.
  for (const ReadMessage& m : contents.messages) {
    if (contents.topics[m.channel] != "/can") continue;
    const nlohmann::json frame = nlohmann::json::parse(m.data);
    EXPECT_EQ(frame.at("iface"), "vcan0");
    EXPECT_EQ(frame.at("id"), 0x181);
    const auto expected = static_cast<double>(kStartNs + manifest.wall_minus_runtime_ns);
    EXPECT_NEAR(static_cast<double>(m.log_time), expected, 1e6);
    break;
  }

  // Any one damaged byte is caught: the CRCs and magic cover every byte of the file.
  const std::size_t step = std::max<std::size_t>(1, bytes.size() / 97);
  for (std::size_t at = 0; at < bytes.size(); at += step) {
    std::string damaged = bytes;
    damaged[at] = static_cast<char>(damaged[at] ^ 0x10);
    EXPECT_THROW((void)verify_mcap(damaged), Malformed) << "byte " << at << " of " << bytes.size();
  }
  std::string last = bytes;
  last[bytes.size() - 9] = static_cast<char>(last[bytes.size() - 9] ^ 0x01);  // the summary CRC
  EXPECT_THROW((void)verify_mcap(last), Malformed);
}

TEST(McapExport, ATornTailIsExportedUpToTheLossAndReported) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  const RecordedCounts recorded = record_session(dir, clock);
  // A writer killed mid-record: the camera stream's last record loses its last 10 bytes, and the
  // CAN log ends inside a line.
  const std::string camera = read_bytes(dir.file("camera.rec"));
  write_bytes(dir.file("camera.rec"), camera.substr(0, camera.size() - 10));
  const std::string can = read_bytes(dir.file("can.log"));
  write_bytes(dir.file("can.log"), can + "(1700000000.000300) vcan0 18");

  const std::string output = dir.path() + "/../torn.mcap";
  const McapExportReport report = export_mcap(dir.path(), output);
  ASSERT_EQ(report.losses.size(), 2U) << format_export_report(report);
  EXPECT_NE(report.losses[0].find("camera.rec: offset "), std::string::npos) << report.losses[0];
  EXPECT_NE(report.losses[1].find("can.log:25: last line (28 bytes)"), std::string::npos)
      << report.losses[1];
  const std::string text = format_export_report(report);
  EXPECT_NE(text.find("lost: "), std::string::npos) << text;

  McapContents contents;
  ASSERT_NO_THROW(contents = verify_mcap(read_bytes(output)));
  EXPECT_EQ(contents.messages_per_topic["/camera"], recorded.per_topic.at("/camera") - 1);
  EXPECT_EQ(contents.messages_per_topic["/can"], recorded.per_topic.at("/can"));
}

TEST(McapExport, CorruptionIsAnErrorNamingFileAndOffsetAndLeavesNoFile) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  (void)record_session(dir, clock);
  std::string telemetry = read_bytes(dir.file("telemetry.rec"));
  telemetry[kFileHeaderBytes + kRecordHeaderBytes + 2] ^= 0x20;  // the first payload
  write_bytes(dir.file("telemetry.rec"), telemetry);
  const std::string output = dir.path() + "/../corrupt.mcap";
  try {
    (void)export_mcap(dir.path(), output);
    ADD_FAILURE() << "a corrupt stream was exported";
  } catch (const SessionError& e) {
    EXPECT_NE(std::string(e.what()).find("telemetry.rec: offset 32:"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(output));
  EXPECT_FALSE(std::filesystem::exists(output + ".tmp"));

  // A malformed CAN line names its line.
  TempSessionDir dir2;
  ManualClock clock2(kStartNs);
  (void)record_session(dir2, clock2);
  write_bytes(dir2.file("can.log"), read_bytes(dir2.file("can.log")) + "garbage\n");
  try {
    (void)export_mcap(dir2.path(), output);
    ADD_FAILURE() << "a malformed CAN log was exported";
  } catch (const SessionError& e) {
    EXPECT_NE(std::string(e.what()).find("can.log:25: "), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(output));
}

TEST(McapExport, AnyDamagedSessionByteExportsOrIsRefusedNeverAnythingElse) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  (void)record_session(dir, clock);
  const std::string scratch = dir.path() + "/../scratch";
  const std::string output = dir.path() + "/../damaged.mcap";
  std::size_t refused = 0;
  for (const std::string file : {"camera.rec", "events.rec", "telemetry.rec", "can.log"}) {
    const std::string original = read_bytes(dir.file(file));
    const std::size_t step = std::max<std::size_t>(1, original.size() / 23);
    for (std::size_t at = 0; at < original.size(); at += step) {
      std::filesystem::remove_all(scratch);
      std::filesystem::copy(dir.path(), scratch);
      std::string damaged = original;
      damaged[at] = static_cast<char>(damaged[at] ^ 0x5A);
      write_bytes(scratch + "/" + file, damaged);
      try {
        (void)export_mcap(scratch, output);
        EXPECT_NO_THROW((void)verify_mcap(read_bytes(output))) << file << " byte " << at;
      } catch (const SessionError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(file), std::string::npos) << what;
        ++refused;
      }
    }
  }
  EXPECT_GT(refused, 0U);
}

}  // namespace
