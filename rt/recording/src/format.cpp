#include "rhp/recording/format.h"

#include <array>
#include <cstring>

namespace rhp::recording {

namespace {

constexpr std::uint32_t kCrc32cPolynomial = 0x82F63B78u;  // reflected Castagnoli

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t crc = i;
    for (int bit = 0; bit < 8; ++bit) crc = (crc >> 1) ^ ((crc & 1u) ? kCrc32cPolynomial : 0u);
    table[i] = crc;
  }
  return table;
}

constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

constexpr const char* kStreamNames[kStreamCount] = {"scene",  "decision", "telemetry", "command",
                                                    "events", "camera",   "dds"};

}  // namespace

const char* to_string(Stream stream) noexcept {
  const auto index = static_cast<std::size_t>(stream);
  return index < kStreamCount ? kStreamNames[index] : "unknown";
}

std::optional<Stream> parse_stream(std::string_view name) noexcept {
  for (const Stream stream : kAllStreams) {
    if (name == to_string(stream)) return stream;
  }
  return std::nullopt;
}

std::optional<DdsRecordTopic> dds_record_topic(std::uint16_t type) noexcept {
  switch (type) {
    case kDdsSceneStateType:
      return DdsRecordTopic{"SceneState", "rhp_dds::SceneState"};
    case kDdsPlannerDecisionType:
      return DdsRecordTopic{"PlannerDecision", "rhp_dds::PlannerDecision"};
    case kDdsArmTelemetryType:
      return DdsRecordTopic{"ArmTelemetry", "rhp_dds::ArmTelemetry"};
    case kDdsCommandType:
      return DdsRecordTopic{"Command", "rhp_dds::Command"};
    case kDdsHealthType:
      return DdsRecordTopic{"Health", "rhp_dds::Health"};
    default:
      return std::nullopt;
  }
}

std::string stream_file_name(Stream stream) {
  return std::string(to_string(stream)) + ".rec";
}

std::uint32_t crc32c_portable(const void* data, std::size_t size, std::uint32_t crc) noexcept {
  const auto* bytes = static_cast<const unsigned char*>(data);
  crc = ~crc;
  for (std::size_t i = 0; i < size; ++i) crc = kCrcTable[(crc ^ bytes[i]) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
namespace {
// SSE 4.2's crc32 instruction computes this very CRC (Castagnoli, reflected), 8 bytes a step:
// a replay reads every byte of a long camera stream through it.
__attribute__((target("sse4.2"))) std::uint32_t crc32c_sse42(const void* data, std::size_t size,
                                                             std::uint32_t crc) noexcept {
  const auto* bytes = static_cast<const unsigned char*>(data);
  std::uint64_t c = ~crc;
  for (; size >= 8; size -= 8, bytes += 8) {
    std::uint64_t word = 0;
    std::memcpy(&word, bytes, 8);  // little-endian load, any alignment
    c = __builtin_ia32_crc32di(c, word);
  }
  auto c32 = static_cast<std::uint32_t>(c);
  for (; size > 0; --size, ++bytes) c32 = __builtin_ia32_crc32qi(c32, *bytes);
  return ~c32;
}
bool have_sse42() noexcept {
  // Initialised on first use, after the CPU model is known (also from a static constructor).
  static const bool have = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("sse4.2") != 0;
  }();
  return have;
}
}  // namespace

std::uint32_t crc32c(const void* data, std::size_t size, std::uint32_t crc) noexcept {
  return have_sse42() ? crc32c_sse42(data, size, crc) : crc32c_portable(data, size, crc);
}
#else
std::uint32_t crc32c(const void* data, std::size_t size, std::uint32_t crc) noexcept {
  return crc32c_portable(data, size, crc);
}
#endif

void encode_file_header(Stream stream, unsigned char* out) noexcept {
  std::memset(out, 0, kFileHeaderBytes);
  std::memcpy(out, kFileMagic, sizeof kFileMagic);
  put_u16(out + 8, static_cast<std::uint16_t>(kFormatVersion));
  put_u16(out + 10, static_cast<std::uint16_t>(kFileHeaderBytes));
  const char* name = to_string(stream);
  std::memcpy(out + 12, name, std::strlen(name));  // every name is shorter than 16 bytes
  put_u32(out + 28, crc32c(out, 28));
}

void encode_record_header(std::uint32_t payload_bytes, std::uint16_t type, std::int64_t stamp_ns,
                          unsigned char* out) noexcept {
  put_u32(out, kRecordSync);
  put_u32(out + 4, payload_bytes);
  put_u16(out + 8, type);
  put_u16(out + 10, 0);
  put_u64(out + 12, static_cast<std::uint64_t>(stamp_ns));
  put_u32(out + 20, crc32c(out, 20));
}

void encode_camera_header(const CameraFrameHeader& header, unsigned char* out) noexcept {
  put_u64(out, header.sequence);
  put_u64(out + 8, static_cast<std::uint64_t>(header.capture_ns));
  put_u32(out + 16, header.width);
  put_u32(out + 20, header.height);
}

bool decode_camera_header(std::string_view payload, CameraFrameHeader& header) noexcept {
  if (payload.size() < kCameraHeaderBytes) return false;
  const auto* p = reinterpret_cast<const unsigned char*>(payload.data());
  header.sequence = get_u64(p);
  header.capture_ns = static_cast<std::int64_t>(get_u64(p + 8));
  header.width = get_u32(p + 16);
  header.height = get_u32(p + 20);
  return true;
}

}  // namespace rhp::recording
