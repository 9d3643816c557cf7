#pragma once
// The session format, version 1 (docs/session-format.md is the reference; this header is its
// vocabulary). A session is a directory:
//
//   manifest.json      written first, atomically (temp file, fsync, rename, fsync of the dir)
//   can.log            can-utils `candump -l` log of every CAN frame (+ can.log.time), optional
//   <stream>.rec       one append-only file of framed records per stream (see Stream)
//
// A stream file is a 32-byte file header followed by records, each
//
//   offset size
//        0    4  sync word kRecordSync (little-endian)
//        4    4  payload length in bytes, <= kMaxPayloadBytes
//        8    2  record type (stream-specific, see the k*Type constants)
//       10    2  flags (0 in version 1)
//       12    8  stamp: int64 ns on the session's runtime clock (monotonic)
//       20    4  CRC32C of bytes 0..19
//       24    n  payload
//     24+n    4  CRC32C of the payload
//
// All integers little-endian. The header CRC lets a reader tell a corrupt length (an error) from a
// record cut short by the end of the file (a torn tail: the process died while writing it).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace rhp::recording {

inline constexpr int kFormatVersion = 1;
inline constexpr std::string_view kFormatName = "rhp-session";
inline constexpr std::string_view kManifestFile = "manifest.json";
inline constexpr std::string_view kCanLogFile = "can.log";

/// File header: magic (8), format version u16, header size u16, stream name (16 bytes, ASCII,
/// NUL-padded), CRC32C of bytes 0..27.
inline constexpr char kFileMagic[8] = {'R', 'H', 'P', 'R', 'E', 'C', '\r', '\n'};
inline constexpr std::size_t kFileHeaderBytes = 32;
inline constexpr std::size_t kStreamNameBytes = 16;

inline constexpr std::uint32_t kRecordSync = 0x1F5EC0DEu;
inline constexpr std::size_t kRecordHeaderBytes = 24;
inline constexpr std::size_t kRecordTrailerBytes = 4;
inline constexpr std::uint32_t kMaxPayloadBytes = 64u << 20;  ///< 64 MiB

/// The record streams of a session. Each is one file, "<name>.rec".
enum class Stream : std::uint8_t {
  kScene = 0,      ///< the perceived scene (JSON)
  kDecision = 1,   ///< the planner's decisions as the executive took them (JSON)
  kTelemetry = 2,  ///< the control loop, per cycle (JSON)
  kCommand = 3,    ///< commands handed to the arm (JSON)
  kEvents = 4,     ///< the daemon's events: faults, holds, planner misses, recorder notes (JSON)
  kCamera = 5,     ///< encoded camera frames (binary header + JPEG/PNG bytes)
  kDds = 6,        ///< the samples published on DDS, as CDR (binary), and their IDL
};
inline constexpr std::size_t kStreamCount = 7;
inline constexpr Stream kAllStreams[kStreamCount] = {
    Stream::kScene,  Stream::kDecision, Stream::kTelemetry, Stream::kCommand,
    Stream::kEvents, Stream::kCamera,   Stream::kDds};
/// Whether a session's manifest may lack the stream: one added to the format after sessions
/// without it were written (readers treat it as empty).
[[nodiscard]] constexpr bool is_optional_stream(Stream stream) noexcept {
  return stream == Stream::kDds;
}

[[nodiscard]] const char* to_string(Stream stream) noexcept;
/// "scene" -> Stream::kScene; nullopt for an unknown name.
[[nodiscard]] std::optional<Stream> parse_stream(std::string_view name) noexcept;
/// "<name>.rec".
[[nodiscard]] std::string stream_file_name(Stream stream);
/// True for the streams whose payloads are JSON text (all but the camera and DDS).
[[nodiscard]] constexpr bool is_json_stream(Stream stream) noexcept {
  return stream != Stream::kCamera && stream != Stream::kDds;
}

// Record types. A type names the payload's schema within its stream (docs/session-format.md).
inline constexpr std::uint16_t kSceneStateType = 1;       ///< scene: one perceived scene
inline constexpr std::uint16_t kPerceptionType = 2;       ///< scene: one camera frame's perception
inline constexpr std::uint16_t kDecisionType = 1;         ///< decision: one decision
inline constexpr std::uint16_t kStageTimingType = 2;      ///< decision: one action's stage times
inline constexpr std::uint16_t kStageSummaryType = 3;     ///< decision: stage histograms at close
inline constexpr std::uint16_t kTelemetryCycleType = 1;   ///< telemetry: one control cycle
inline constexpr std::uint16_t kCommandType = 1;          ///< command: one command
inline constexpr std::uint16_t kEventType = 1;            ///< events: a daemon event
inline constexpr std::uint16_t kRecorderDropsType = 100;  ///< events: records a producer lost
inline constexpr std::uint16_t kRecorderEndType = 101;    ///< events: the session closed cleanly
inline constexpr std::uint16_t kCameraJpegType = 1;       ///< camera: a JPEG frame
inline constexpr std::uint16_t kCameraPngType = 2;        ///< camera: a PNG frame
/// dds: the IDL (OMG IDL 4 text) of the types the samples below are instances of; written once,
/// before any sample.
inline constexpr std::uint16_t kDdsIdlType = 1;
/// dds: one published sample, CDR with its 4-byte encapsulation header; the type is the topic:
inline constexpr std::uint16_t kDdsSceneStateType = 10;       ///< rhp_dds::SceneState
inline constexpr std::uint16_t kDdsPlannerDecisionType = 11;  ///< rhp_dds::PlannerDecision
inline constexpr std::uint16_t kDdsArmTelemetryType = 12;     ///< rhp_dds::ArmTelemetry
inline constexpr std::uint16_t kDdsCommandType = 13;          ///< rhp_dds::Command
inline constexpr std::uint16_t kDdsHealthType = 14;           ///< rhp_dds::Health
struct DdsRecordTopic {
  const char* topic;     ///< the DDS topic name, e.g. "SceneState"
  const char* idl_type;  ///< e.g. "rhp_dds::SceneState"
};
/// The topic of a dds sample record type; nullopt for another type.
[[nodiscard]] std::optional<DdsRecordTopic> dds_record_topic(std::uint16_t type) noexcept;

/// The camera payload's fixed header (little-endian), followed by the encoded image:
/// sequence u64 (the camera's frame counter), capture stamp i64 (ns, runtime clock: when the
/// sensor delivered the frame, before encoding), width u32, height u32.
inline constexpr std::size_t kCameraHeaderBytes = 24;
struct CameraFrameHeader {
  std::uint64_t sequence = 0;
  std::int64_t capture_ns = 0;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
};
/// Writes the header into `out` (kCameraHeaderBytes bytes).
void encode_camera_header(const CameraFrameHeader& header, unsigned char* out) noexcept;
/// Reads it back; false if `payload` is shorter than kCameraHeaderBytes.
[[nodiscard]] bool decode_camera_header(std::string_view payload,
                                        CameraFrameHeader& header) noexcept;

// Little-endian helpers (the format does not depend on the host's byte order).
inline void put_u16(unsigned char* p, std::uint16_t v) noexcept {
  p[0] = static_cast<unsigned char>(v);
  p[1] = static_cast<unsigned char>(v >> 8);
}
inline void put_u32(unsigned char* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
inline void put_u64(unsigned char* p, std::uint64_t v) noexcept {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
[[nodiscard]] inline std::uint16_t get_u16(const unsigned char* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
[[nodiscard]] inline std::uint32_t get_u32(const unsigned char* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
[[nodiscard]] inline std::uint64_t get_u64(const unsigned char* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

/// CRC32C (Castagnoli, reflected polynomial 0x82F63B78, init and final xor 0xFFFFFFFF) of
/// `size` bytes, continuing from `crc` (0 to start). crc32c("123456789") == 0xE3069283.
/// The CPU's crc32 instruction where it has one (x86-64 SSE 4.2), else crc32c_portable.
[[nodiscard]] std::uint32_t crc32c(const void* data, std::size_t size,
                                   std::uint32_t crc = 0) noexcept;
/// The same CRC a byte at a time from a table: the reference crc32c must equal.
[[nodiscard]] std::uint32_t crc32c_portable(const void* data, std::size_t size,
                                            std::uint32_t crc = 0) noexcept;

/// Fills the 32-byte file header of `stream`.
void encode_file_header(Stream stream, unsigned char* out) noexcept;
/// Fills a record header (kRecordHeaderBytes) including its CRC.
void encode_record_header(std::uint32_t payload_bytes, std::uint16_t type, std::int64_t stamp_ns,
                          unsigned char* out) noexcept;

/// A session directory or file that cannot be created, written or read as the format says.
/// what() names the file and, where one applies, the field or byte offset.
class SessionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace rhp::recording
