#pragma once
// A writer of indexed MCAP files (https://mcap.dev/spec, major version 0), the container
// Foxglove opens. The file it writes:
//
//   magic  Header  Metadata*  Chunk MessageIndex* ... Chunk MessageIndex*  DataEnd
//   Schema* Channel* Statistics ChunkIndex* MetadataIndex*   (the summary, grouped by opcode)
//   SummaryOffset*  Footer  magic
//
// Chunks are uncompressed (compression ""). A schema and a channel are written into the chunk of
// their first message, so every chunk can be decoded with what precedes it; the summary repeats
// them all. Each chunk is followed by one MessageIndex per channel it holds (log_time and the
// message's offset in the chunk's records, sorted by log_time), and the summary holds a
// ChunkIndex for every chunk pointing at it and at those indexes.
//
// CRCs are CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, as zlib's crc32): each chunk's
// uncompressed_crc over its records; DataEnd's data_section_crc over every byte of the file
// before the DataEnd record (leading magic and Header included, as the reference writers do);
// the Footer's summary_crc over every byte from the first summary record through the Footer's
// summary_offset_start field.
//
// Errors: a file that cannot be written throws SessionError naming it; the caller chooses where
// a half-written file goes (mcap_export.h writes a temporary file and renames it).

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace rhp::recording {

/// CRC-32 (IEEE, zlib's crc32) of `size` bytes, continuing from `crc` (0 to start).
/// crc32_ieee("123456789") == 0xCBF43926.
[[nodiscard]] std::uint32_t crc32_ieee(const void* data, std::size_t size,
                                       std::uint32_t crc = 0) noexcept;

class McapWriter {
 public:
  /// Opens (truncates) `path` and writes the magic and the Header (`library` names the writer).
  /// `chunk_bytes`: a chunk is closed once its records reach this size.
  McapWriter(const std::string& path, const std::string& library,
             std::size_t chunk_bytes = 1u << 20);
  /// Closes the file without finishing it if close() was not called (an incomplete file).
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Registers a schema (e.g. encoding "jsonschema", `data` the JSON schema text); returns its
  /// id (1, 2, ...).
  std::uint16_t add_schema(const std::string& name, const std::string& encoding,
                           const std::string& data);
  /// Registers a channel on `schema_id` (0: none); returns its id (0, 1, ...).
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic,
                            const std::string& message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  /// Writes a Metadata record (name and key/value pairs: provenance such as the software
  /// version) into the data section, outside any chunk; the summary indexes it.
  void write_metadata(const std::string& name, const std::map<std::string, std::string>& values);
  /// Appends one message. Times are ns since the Unix epoch (Foxglove's convention). Messages
  /// need not arrive in log_time order: the indexes record each chunk's range and sort entries.
  void write_message(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time,
                     std::uint64_t publish_time, std::string_view data);
  /// Writes the last chunk, DataEnd, the summary, the summary offsets, the Footer and the
  /// closing magic, and closes the file.
  void close();

  [[nodiscard]] std::uint64_t message_count() const noexcept { return message_count_; }
  [[nodiscard]] std::uint32_t chunk_count() const noexcept { return chunk_count_; }
  [[nodiscard]] std::uint64_t bytes_written() const noexcept { return offset_; }
  /// Messages written on channel `id` so far.
  [[nodiscard]] std::uint64_t channel_message_count(std::uint16_t id) const {
    return channels_.at(id).messages;
  }
  [[nodiscard]] const std::string& channel_topic(std::uint16_t id) const {
    return channels_.at(id).topic;
  }
  [[nodiscard]] std::size_t channel_count() const noexcept { return channels_.size(); }

 private:
  struct Schema {
    std::string name;
    std::string encoding;
    std::string data;
    bool in_data_section = false;
  };
  struct Channel {
    std::uint16_t schema_id = 0;
    std::string topic;
    std::string message_encoding;
    std::map<std::string, std::string> metadata;
    bool in_data_section = false;
    std::uint64_t messages = 0;
  };
  struct ChunkIndex {
    std::uint64_t start_time = 0;
    std::uint64_t end_time = 0;
    std::uint64_t chunk_offset = 0;
    std::uint64_t chunk_length = 0;
    std::map<std::uint16_t, std::uint64_t> message_index_offsets;
    std::uint64_t message_index_length = 0;
    std::uint64_t records_size = 0;
  };

  void write_raw(const void* data, std::size_t size);
  void write_record(std::uint8_t opcode, const std::string& content);
  std::string schema_record(std::uint16_t id) const;
  std::string channel_record(std::uint16_t id) const;
  void append_to_chunk(std::uint8_t opcode, const std::string& content);
  void flush_chunk();

  std::string path_;
  std::FILE* file_ = nullptr;
  std::size_t chunk_bytes_;
  std::uint64_t offset_ = 0;
  std::uint32_t data_crc_ = 0;
  bool crc_data_ = true;           ///< bytes written so far are in the data section
  std::vector<Schema> schemas_;    ///< id = index + 1
  std::vector<Channel> channels_;  ///< id = index
  // The open chunk.
  std::string chunk_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::uint64_t chunk_start_ = 0;
  std::uint64_t chunk_end_ = 0;
  std::uint64_t chunk_messages_ = 0;
  std::vector<ChunkIndex> chunk_indexes_;
  struct MetadataIndex {
    std::uint64_t offset = 0;
    std::uint64_t length = 0;
    std::string name;
  };
  std::vector<MetadataIndex> metadata_indexes_;
  std::uint64_t message_count_ = 0;
  std::uint32_t chunk_count_ = 0;
  std::uint64_t start_time_ = 0;
  std::uint64_t end_time_ = 0;
  bool closed_ = false;
};

}  // namespace rhp::recording
