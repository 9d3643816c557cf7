#pragma once
// Reading CAN logs as can-utils writes them: every line `candump -l`, `candump -L` and their
// `-x` variants produce, and what `canplayer` reads (can-utils lib.c snprintf_canframe and
// candump.c are the reference). One frame a line:
//
//   (1700000000.123456) can0 123#DEADBEEF        classic, 3-digit 11-bit identifier
//   (1700000000.123456) can0 1ABCDEF0#01         extended, 8-digit 29-bit identifier
//   (1700000000.123456) can0 20000004#0004000000000000   error frame (CAN_ERR_FLAG 0x20000000)
//   (1700000000.123456) can0 123#R   123#R4   123#R8_D   remote frame, optional length (and a
//                                                raw DLC 9..F after '_' when the length is 8)
//   (1700000000.123456) can0 123#1122334455667788_C      8 data bytes with a raw DLC 9..F
//   (1700000000.123456) can0 123##5001122        CAN FD: '##', one hex digit of flags (BRS 1,
//                                                ESI 2, FDF 4), then 0..64 data bytes
//   (1700000000.123456) can0 123#11 R            `-x`: " R" received, " T" sent by this host
//
// The timestamp has 6 decimals (µs), or 9 with `candump -N`; `-t z` writes seconds since the
// first frame with at least 3 digits. candump right-aligns interface names to the longest one it
// has seen, so several spaces may precede a short name. A '.' between data bytes (cansend's
// separator) is accepted. `candump -d` writes drop notes into the log:
//
//   DROPCOUNT: dropped 3 CAN frames on 'can0' socket (total drops 7)
//
// CAN XL lines (5-digit priority/VCID) are refused with a message saying so: rhp has no XL bus.
// Blank lines are skipped; any other line that is not one of the above is malformed and refused
// with its line number and what is wrong.

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "rhp/hal/can/frame.h"

namespace rhp::hal::can {

/// A log file line that is not in the can-utils format; what() starts with "<source>:<line>:".
class CanLogError : public std::runtime_error {
 public:
  CanLogError(const std::string& source, std::size_t line, const std::string& what);
  [[nodiscard]] std::size_t line() const { return line_; }

 private:
  std::size_t line_;
};

/// Which way a frame went, as `candump -x` marks it; kUnknown without `-x`.
enum class CanLogDirection : std::uint8_t { kUnknown, kReceived, kTransmitted };

/// What one log line holds.
enum class CanLogLineKind : std::uint8_t {
  kFrame,     ///< a CAN CC (classic) or CAN FD frame
  kDropNote,  ///< a "DROPCOUNT:" note of frames the socket lost
};

inline constexpr std::size_t kCanFdMaxData = 64;
inline constexpr std::uint8_t kCanFdBrs = 0x01;  ///< bit rate switch (linux/can.h CANFD_BRS)
inline constexpr std::uint8_t kCanFdEsi = 0x02;  ///< error state indicator (CANFD_ESI)
inline constexpr std::uint8_t kCanFdFdf = 0x04;  ///< FD frame marker (CANFD_FDF)

/// One line of a can-utils log, able to hold everything the format carries (the hal CanFrame
/// holds classic frames only: to_classic_frame converts where that is all a caller wants).
struct CanLogRecord {
  CanLogLineKind kind = CanLogLineKind::kFrame;
  std::int64_t timestamp_ns = 0;  ///< as written (wall-clock based for candump -l), ns
  std::string iface;              ///< for a drop note: the socket's interface
  std::uint32_t id = 0;           ///< identifier without flag bits; error class bits for error
  bool extended = false;          ///< 29-bit identifier
  bool rtr = false;               ///< remote transmission request (classic only)
  bool error = false;             ///< error frame (CAN_ERR_FLAG in the written identifier)
  bool fd = false;                ///< CAN FD frame ('##')
  std::uint8_t fd_flags = 0;      ///< the flags digit as written (kCanFdBrs | kCanFdEsi | ...)
  std::uint8_t raw_dlc = 0;       ///< a classic frame's raw DLC 9..15 after '_', else 0
  std::uint8_t len = 0;           ///< data bytes (for a remote frame: the requested length)
  std::array<std::uint8_t, kCanFdMaxData> data{};
  CanLogDirection direction = CanLogDirection::kUnknown;
  std::uint64_t dropped_frames = 0;  ///< a drop note's "dropped N"
};

/// Parses one line (without its newline; a trailing '\r' is ignored). Throws
/// CanLogError(source, line_number, what is wrong) for a malformed or blank line.
[[nodiscard]] CanLogRecord parse_log_record(std::string_view line, std::size_t line_number,
                                            const std::string& source = "<log>");

/// The classic frame a record carries; false for a CAN FD frame or a drop note.
[[nodiscard]] bool to_classic_frame(const CanLogRecord& record, CanFrame& out) noexcept;

/// The kinds `rhp can-log check` counts; each frame is exactly one of them.
enum class CanLogFrameClass : std::uint8_t {
  kClassic,   ///< CAN CC data frame, 11-bit identifier
  kExtended,  ///< CAN CC data frame, 29-bit identifier
  kRemote,    ///< CAN CC remote frame (either identifier length)
  kFd,        ///< CAN FD frame (either identifier length)
  kError,     ///< error frame
};
inline constexpr std::size_t kCanLogFrameClassCount = 5;
[[nodiscard]] const char* to_string(CanLogFrameClass frame_class) noexcept;
[[nodiscard]] CanLogFrameClass classify(const CanLogRecord& record) noexcept;

struct CanLogInterfaceCounts {
  std::array<std::uint64_t, kCanLogFrameClassCount> frames{};  ///< by CanLogFrameClass
  std::uint64_t received = 0;                                  ///< frames marked " R" (candump -x)
  std::uint64_t transmitted = 0;                               ///< frames marked " T"
  std::uint64_t dropped = 0;  ///< frames the drop notes say the socket lost
  [[nodiscard]] std::uint64_t total() const noexcept;
};

/// What a whole log holds, from check_log_file.
struct CanLogSummary {
  std::string path;
  std::uint64_t lines = 0;   ///< lines read (blank ones included)
  std::uint64_t frames = 0;  ///< frame lines, all interfaces
  std::uint64_t drop_notes = 0;
  std::map<std::string, CanLogInterfaceCounts> interfaces;
  std::int64_t first_stamp_ns = 0;  ///< valid when frames > 0
  std::int64_t last_stamp_ns = 0;
  std::int64_t min_stamp_ns = 0;
  std::int64_t max_stamp_ns = 0;
  /// Frames stamped earlier than the frame before them (candump stamps each socket's frames
  /// with the kernel's receive time, so a log of several sockets can go backwards slightly).
  std::uint64_t backward_steps = 0;
  std::int64_t largest_backward_step_ns = 0;
  std::size_t first_backward_line = 0;  ///< 0 if none
  /// A last line without its newline (the writer stopped mid-line): not parsed, not counted.
  bool torn_tail = false;
  std::uint64_t torn_tail_bytes = 0;
  std::string error;  ///< "<path>:<line>: <what>"; empty when every line parsed
  [[nodiscard]] bool ok() const noexcept { return error.empty(); }
};

/// Reads and summarises a whole log, stopping at the first malformed line (error names it).
/// A file that cannot be opened is an error too, never an exception.
[[nodiscard]] CanLogSummary check_log_file(const std::string& path);
/// Human-readable summary, one line per interface.
[[nodiscard]] std::string format_summary(const CanLogSummary& summary);

}  // namespace rhp::hal::can
