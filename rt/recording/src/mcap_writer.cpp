#include "rhp/recording/mcap_writer.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>

#include "rhp/recording/format.h"

namespace rhp::recording {
namespace {

constexpr unsigned char kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

// Opcodes (spec "Records").
constexpr std::uint8_t kOpHeader = 0x01;
constexpr std::uint8_t kOpFooter = 0x02;
constexpr std::uint8_t kOpSchema = 0x03;
constexpr std::uint8_t kOpChannel = 0x04;
constexpr std::uint8_t kOpMessage = 0x05;
constexpr std::uint8_t kOpChunk = 0x06;
constexpr std::uint8_t kOpMessageIndex = 0x07;
constexpr std::uint8_t kOpChunkIndex = 0x08;
constexpr std::uint8_t kOpStatistics = 0x0B;
constexpr std::uint8_t kOpMetadata = 0x0C;
constexpr std::uint8_t kOpMetadataIndex = 0x0D;
constexpr std::uint8_t kOpSummaryOffset = 0x0E;
constexpr std::uint8_t kOpDataEnd = 0x0F;

/// opcode (1) + content length (8).
constexpr std::size_t kRecordPrefixBytes = 9;

std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1U) != 0 ? 0xEDB88320U ^ (c >> 1) : c >> 1;
    table[i] = c;
  }
  return table;
}

// Little-endian serialisation into a growing record (spec "Serialization").
void put8(std::string& out, std::uint8_t v) {
  out.push_back(static_cast<char>(v));
}
void put16(std::string& out, std::uint16_t v) {
  unsigned char b[2];
  put_u16(b, v);
  out.append(reinterpret_cast<const char*>(b), 2);
}
void put32(std::string& out, std::uint32_t v) {
  unsigned char b[4];
  put_u32(b, v);
  out.append(reinterpret_cast<const char*>(b), 4);
}
void put64(std::string& out, std::uint64_t v) {
  unsigned char b[8];
  put_u64(b, v);
  out.append(reinterpret_cast<const char*>(b), 8);
}
void put_string(std::string& out, std::string_view s) {
  put32(out, static_cast<std::uint32_t>(s.size()));
  out.append(s.data(), s.size());
}

std::string record_bytes(std::uint8_t opcode, const std::string& content) {
  std::string out;
  out.reserve(kRecordPrefixBytes + content.size());
  put8(out, opcode);
  put64(out, content.size());
  out += content;
  return out;
}

}  // namespace

std::uint32_t crc32_ieee(const void* data, std::size_t size, std::uint32_t crc) noexcept {
  static const std::array<std::uint32_t, 256> kTable = make_crc_table();
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint32_t c = crc ^ 0xFFFFFFFFU;
  for (std::size_t i = 0; i < size; ++i) c = kTable[(c ^ p[i]) & 0xFFU] ^ (c >> 8);
  return c ^ 0xFFFFFFFFU;
}

McapWriter::McapWriter(const std::string& path, const std::string& library, std::size_t chunk_bytes)
    : path_(path), chunk_bytes_(std::max<std::size_t>(chunk_bytes, 1)) {
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) {
    throw SessionError(path + ": cannot open for writing: " + std::strerror(errno));
  }
  write_raw(kMagic, sizeof kMagic);
  std::string header;
  put_string(header, "");  // profile: none of the well-known ones (ros1, ros2)
  put_string(header, library);
  write_record(kOpHeader, header);
}

McapWriter::~McapWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

std::uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                     const std::string& data) {
  if (schemas_.size() >= 0xFFFE) throw SessionError(path_ + ": too many schemas");
  schemas_.push_back({name, encoding, data, false});
  return static_cast<std::uint16_t>(schemas_.size());
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, const std::string& topic,
                                      const std::string& message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  if (schema_id > schemas_.size()) throw SessionError(path_ + ": channel on an unknown schema");
  if (channels_.size() >= 0xFFFF) throw SessionError(path_ + ": too many channels");
  Channel channel;
  channel.schema_id = schema_id;
  channel.topic = topic;
  channel.message_encoding = message_encoding;
  channel.metadata = metadata;
  channels_.push_back(std::move(channel));
  return static_cast<std::uint16_t>(channels_.size() - 1);
}

void McapWriter::write_raw(const void* data, std::size_t size) {
  if (size == 0) return;
  if (std::fwrite(data, 1, size, file_) != size) {
    throw SessionError(path_ + ": write failed: " + std::strerror(errno));
  }
  if (crc_data_) data_crc_ = crc32_ieee(data, size, data_crc_);
  offset_ += size;
}

void McapWriter::write_record(std::uint8_t opcode, const std::string& content) {
  const std::string bytes = record_bytes(opcode, content);
  write_raw(bytes.data(), bytes.size());
}

std::string McapWriter::schema_record(std::uint16_t id) const {
  const Schema& s = schemas_[id - 1U];
  std::string out;
  put16(out, id);
  put_string(out, s.name);
  put_string(out, s.encoding);
  put_string(out, s.data);  // uint32 length-prefixed bytes, serialised like a string
  return out;
}

std::string McapWriter::channel_record(std::uint16_t id) const {
  const Channel& c = channels_[id];
  std::string out;
  put16(out, id);
  put16(out, c.schema_id);
  put_string(out, c.topic);
  put_string(out, c.message_encoding);
  std::string map;
  for (const auto& [key, value] : c.metadata) {
    put_string(map, key);
    put_string(map, value);
  }
  put32(out, static_cast<std::uint32_t>(map.size()));
  out += map;
  return out;
}

void McapWriter::append_to_chunk(std::uint8_t opcode, const std::string& content) {
  chunk_ += record_bytes(opcode, content);
}

void McapWriter::write_metadata(const std::string& name,
                                const std::map<std::string, std::string>& values) {
  if (closed_) throw SessionError(path_ + ": metadata after close");
  flush_chunk();  // a Metadata record never goes inside a chunk
  std::string content;
  put_string(content, name);
  std::string map;
  for (const auto& [key, value] : values) {
    put_string(map, key);
    put_string(map, value);
  }
  put32(content, static_cast<std::uint32_t>(map.size()));
  content += map;
  MetadataIndex index;
  index.offset = offset_;
  index.name = name;
  write_record(kOpMetadata, content);
  index.length = offset_ - index.offset;
  metadata_indexes_.push_back(std::move(index));
}

void McapWriter::write_message(std::uint16_t channel_id, std::uint32_t sequence,
                               std::uint64_t log_time, std::uint64_t publish_time,
                               std::string_view data) {
  if (closed_) throw SessionError(path_ + ": message after close");
  if (channel_id >= channels_.size()) throw SessionError(path_ + ": message on unknown channel");
  Channel& channel = channels_[channel_id];
  if (!channel.in_data_section) {
    if (channel.schema_id != 0 && !schemas_[channel.schema_id - 1U].in_data_section) {
      append_to_chunk(kOpSchema, schema_record(channel.schema_id));
      schemas_[channel.schema_id - 1U].in_data_section = true;
    }
    append_to_chunk(kOpChannel, channel_record(channel_id));
    channel.in_data_section = true;
  }
  std::string content;
  content.reserve(22 + data.size());
  put16(content, channel_id);
  put32(content, sequence);
  put64(content, log_time);
  put64(content, publish_time);
  content.append(data.data(), data.size());
  chunk_index_[channel_id].emplace_back(log_time, chunk_.size());
  append_to_chunk(kOpMessage, content);
  if (chunk_messages_ == 0) {
    chunk_start_ = chunk_end_ = log_time;
  } else {
    chunk_start_ = std::min(chunk_start_, log_time);
    chunk_end_ = std::max(chunk_end_, log_time);
  }
  if (message_count_ == 0) {
    start_time_ = end_time_ = log_time;
  } else {
    start_time_ = std::min(start_time_, log_time);
    end_time_ = std::max(end_time_, log_time);
  }
  ++chunk_messages_;
  ++message_count_;
  ++channel.messages;
  if (chunk_.size() >= chunk_bytes_) flush_chunk();
}

void McapWriter::flush_chunk() {
  if (chunk_.empty()) return;
  ChunkIndex index;
  index.start_time = chunk_messages_ > 0 ? chunk_start_ : 0;
  index.end_time = chunk_messages_ > 0 ? chunk_end_ : 0;
  index.chunk_offset = offset_;
  index.records_size = chunk_.size();
  std::string content;
  content.reserve(40 + chunk_.size());
  put64(content, index.start_time);
  put64(content, index.end_time);
  put64(content, chunk_.size());  // uncompressed_size
  put32(content, crc32_ieee(chunk_.data(), chunk_.size()));
  put_string(content, "");  // compression: none
  put64(content, chunk_.size());
  content += chunk_;
  write_record(kOpChunk, content);
  index.chunk_length = offset_ - index.chunk_offset;

  const std::uint64_t indexes_start = offset_;
  for (auto& [channel_id, entries] : chunk_index_) {
    // Readers binary-search an index by time: sorted by log_time, file order among equals.
    std::stable_sort(entries.begin(), entries.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    std::string record;
    put16(record, channel_id);
    put32(record, static_cast<std::uint32_t>(entries.size() * 16));
    for (const auto& [time, chunk_offset] : entries) {
      put64(record, time);
      put64(record, chunk_offset);
    }
    index.message_index_offsets[channel_id] = offset_;
    write_record(kOpMessageIndex, record);
  }
  index.message_index_length = offset_ - indexes_start;
  chunk_indexes_.push_back(std::move(index));
  ++chunk_count_;
  chunk_.clear();
  chunk_index_.clear();
  chunk_messages_ = 0;
}

void McapWriter::close() {
  if (closed_) return;
  flush_chunk();
  closed_ = true;

  std::string data_end;
  put32(data_end, data_crc_);
  crc_data_ = false;
  write_record(kOpDataEnd, data_end);

  // The summary, grouped by opcode; each group's place goes into a SummaryOffset.
  struct Group {
    std::uint8_t opcode;
    std::uint64_t start;
    std::uint64_t length;
  };
  std::vector<Group> groups;
  const std::uint64_t summary_start = offset_;
  std::uint32_t summary_crc = 0;
  auto summary_record = [&](std::uint8_t opcode, const std::string& content) {
    const std::string bytes = record_bytes(opcode, content);
    if (groups.empty() || groups.back().opcode != opcode) groups.push_back({opcode, offset_, 0});
    summary_crc = crc32_ieee(bytes.data(), bytes.size(), summary_crc);
    write_raw(bytes.data(), bytes.size());
    groups.back().length += bytes.size();
  };
  for (std::uint16_t id = 1; id <= schemas_.size(); ++id) {
    summary_record(kOpSchema, schema_record(id));
  }
  for (std::size_t id = 0; id < channels_.size(); ++id) {
    summary_record(kOpChannel, channel_record(static_cast<std::uint16_t>(id)));
  }
  std::string stats;
  put64(stats, message_count_);
  put16(stats, static_cast<std::uint16_t>(schemas_.size()));
  put32(stats, static_cast<std::uint32_t>(channels_.size()));
  put32(stats, 0);  // attachments
  put32(stats, static_cast<std::uint32_t>(metadata_indexes_.size()));
  put32(stats, chunk_count_);
  put64(stats, message_count_ > 0 ? start_time_ : 0);
  put64(stats, message_count_ > 0 ? end_time_ : 0);
  std::string counts;
  for (std::size_t id = 0; id < channels_.size(); ++id) {
    put16(counts, static_cast<std::uint16_t>(id));
    put64(counts, channels_[id].messages);
  }
  put32(stats, static_cast<std::uint32_t>(counts.size()));
  stats += counts;
  summary_record(kOpStatistics, stats);
  for (const ChunkIndex& index : chunk_indexes_) {
    std::string record;
    put64(record, index.start_time);
    put64(record, index.end_time);
    put64(record, index.chunk_offset);
    put64(record, index.chunk_length);
    std::string offsets;
    for (const auto& [channel_id, offset] : index.message_index_offsets) {
      put16(offsets, channel_id);
      put64(offsets, offset);
    }
    put32(record, static_cast<std::uint32_t>(offsets.size()));
    record += offsets;
    put64(record, index.message_index_length);
    put_string(record, "");
    put64(record, index.records_size);  // compressed_size
    put64(record, index.records_size);  // uncompressed_size
    summary_record(kOpChunkIndex, record);
  }

  for (const MetadataIndex& index : metadata_indexes_) {
    std::string record;
    put64(record, index.offset);
    put64(record, index.length);
    put_string(record, index.name);
    summary_record(kOpMetadataIndex, record);
  }

  const std::uint64_t summary_offset_start = offset_;
  for (const Group& group : groups) {
    std::string record;
    put8(record, group.opcode);
    put64(record, group.start);
    put64(record, group.length);
    const std::string bytes = record_bytes(kOpSummaryOffset, record);
    summary_crc = crc32_ieee(bytes.data(), bytes.size(), summary_crc);
    write_raw(bytes.data(), bytes.size());
  }

  // The Footer's CRC covers the summary through its own summary_offset_start field.
  std::string footer;
  put8(footer, kOpFooter);
  put64(footer, 20);
  put64(footer, summary_start);
  put64(footer, summary_offset_start);
  summary_crc = crc32_ieee(footer.data(), footer.size(), summary_crc);
  put32(footer, summary_crc);
  write_raw(footer.data(), footer.size());
  write_raw(kMagic, sizeof kMagic);

  const bool flushed = std::fflush(file_) == 0;
  const int close_result = std::fclose(file_);
  file_ = nullptr;
  if (!flushed || close_result != 0) {
    throw SessionError(path_ + ": write failed: " + std::strerror(errno));
  }
}

}  // namespace rhp::recording
