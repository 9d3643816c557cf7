#include "rhp/hal/can/can_log_record.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

namespace rhp::hal::can {
namespace {

constexpr std::uint32_t kErrFlag = 0x20000000U;
constexpr std::uint32_t kExtendedIdMask = 0x1FFFFFFFU;
constexpr std::uint32_t kStandardIdMax = 0x7FFU;
constexpr std::uint8_t kClassicMaxData = 8;
/// Largest seconds value whose nanoseconds still fit an int64.
constexpr std::uint64_t kMaxSeconds = 9'223'372'035ULL;
constexpr std::string_view kDropPrefix = "DROPCOUNT: dropped ";

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

bool is_digit(char c) {
  return c >= '0' && c <= '9';
}

/// The data lengths a CAN FD frame can have (the DLC codes 0..15).
bool is_fd_length(std::size_t len) {
  return len <= 8 || len == 12 || len == 16 || len == 20 || len == 24 || len == 32 || len == 48 ||
         len == 64;
}

/// A cursor over one line that builds errors naming the source, the line and the column.
class LineParser {
 public:
  LineParser(std::string_view line, std::size_t line_number, const std::string& source)
      : line_(line), number_(line_number), source_(source) {}

  [[noreturn]] void fail(const std::string& why) const {
    std::string shown(line_.substr(0, 100));
    if (line_.size() > 100) shown += "...";
    throw CanLogError(source_, number_,
                      why + " (column " + std::to_string(pos_ + 1) + " of '" + shown + "')");
  }
  [[nodiscard]] bool done() const { return pos_ >= line_.size(); }
  [[nodiscard]] char peek() const { return done() ? '\0' : line_[pos_]; }
  [[nodiscard]] bool take(char c) {
    if (peek() != c || done()) return false;
    ++pos_;
    return true;
  }
  void expect(char c, const char* what) {
    if (!take(c)) fail(std::string("expected ") + what);
  }
  [[nodiscard]] bool take(std::string_view text) {
    if (line_.substr(pos_, text.size()) != text) return false;
    pos_ += text.size();
    return true;
  }
  /// Decimal digits (at least one); their count in `digits`.
  std::uint64_t number(const char* what, std::size_t max_digits, std::size_t* digits = nullptr) {
    const std::size_t start = pos_;
    std::uint64_t value = 0;
    while (!done() && is_digit(peek())) {
      if (pos_ - start >= max_digits) fail(std::string(what) + " has too many digits");
      value = value * 10 + static_cast<std::uint64_t>(peek() - '0');
      ++pos_;
    }
    if (pos_ == start) fail(std::string("expected ") + what);
    if (digits != nullptr) *digits = pos_ - start;
    return value;
  }
  /// One hex digit.
  int nibble(const char* what) {
    const int v = hex_value(peek());
    if (done() || v < 0) fail(std::string(what) + " is not a hexadecimal digit");
    ++pos_;
    return v;
  }
  /// Characters up to (not including) the next space, tab or end.
  std::string_view word() {
    const std::size_t start = pos_;
    while (!done() && peek() != ' ' && peek() != '\t') ++pos_;
    return line_.substr(start, pos_ - start);
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }
  void set_pos(std::size_t pos) { pos_ = pos; }

 private:
  std::string_view line_;
  std::size_t number_;
  const std::string& source_;
  std::size_t pos_ = 0;
};

/// The data bytes of a frame, up to `max_bytes`, with optional '.' separators between them.
void parse_data(LineParser& p, CanLogRecord& record, std::size_t max_bytes, bool stop_at_dlc) {
  std::size_t len = 0;
  while (!p.done() && p.peek() != ' ') {
    if (stop_at_dlc && p.peek() == '_') break;
    if (p.take('.')) continue;
    if (len == max_bytes) {
      p.fail("more than " + std::to_string(max_bytes) + " data bytes");
    }
    const int hi = p.nibble("data");
    if (p.done() || p.peek() == ' ' || p.peek() == '_' || p.peek() == '.') {
      p.fail("odd number of data hex digits");
    }
    const int lo = p.nibble("data");
    record.data[len++] = static_cast<std::uint8_t>((hi << 4) | lo);
  }
  record.len = static_cast<std::uint8_t>(len);
}

/// A classic frame's raw DLC after '_' (lib.c CC_DLC_DELIM): only after a length of 8, 9..F.
void parse_raw_dlc(LineParser& p, CanLogRecord& record) {
  if (!p.take('_')) return;
  if (record.len != kClassicMaxData) p.fail("a raw DLC ('_') follows only a length of 8");
  const int dlc = p.nibble("the raw DLC");
  if (dlc <= kClassicMaxData) p.fail("a raw DLC must be 9..F");
  record.raw_dlc = static_cast<std::uint8_t>(dlc);
}

void parse_frame(LineParser& p, CanLogRecord& record) {
  // Identifier: its digit count says its kind (lib.c parse_canframe).
  const std::size_t id_start = p.pos();
  std::uint32_t id = 0;
  while (!p.done() && p.peek() != '#' && p.peek() != ' ') {
    const int v = p.nibble("the identifier");
    if (p.pos() - id_start > 8) p.fail("identifier has more than 8 hex digits");
    id = (id << 4) | static_cast<std::uint32_t>(v);
  }
  const std::size_t id_digits = p.pos() - id_start;
  if (p.peek() != '#') p.fail("expected '#' after the identifier");
  if (id_digits == 3) {
    if (id > kStandardIdMax) p.fail("standard identifier above 0x7FF");
  } else if (id_digits == 8) {
    if ((id & kErrFlag) != 0) {
      record.error = true;
      id &= ~kErrFlag;
    } else {
      record.extended = true;
    }
    if (id > kExtendedIdMask) p.fail("extended identifier above 0x1FFFFFFF");
  } else if (id_digits == 5) {
    p.fail("CAN XL frames are not supported");
  } else {
    p.fail("identifier must have 3 (standard) or 8 (extended or error) hex digits");
  }
  record.id = id;
  p.expect('#', "'#'");

  if (p.take('#')) {  // CAN FD: flags digit, then up to 64 bytes
    if (record.error) p.fail("an error frame cannot be a CAN FD frame");
    record.fd = true;
    record.fd_flags = static_cast<std::uint8_t>(p.nibble("the CAN FD flags"));
    parse_data(p, record, kCanFdMaxData, false);
    if (!is_fd_length(record.len)) {
      p.fail("CAN FD length " + std::to_string(record.len) +
             " is not one of 0..8, 12, 16, 20, 24, 32, 48, 64");
    }
    return;
  }
  if (p.take('R') || p.take('r')) {
    record.rtr = true;
    if (!p.done() && p.peek() != ' ') {
      const int len = p.nibble("the remote frame length");
      if (len > kClassicMaxData) p.fail("remote frame length above 8");
      record.len = static_cast<std::uint8_t>(len);
      parse_raw_dlc(p, record);
    }
    return;
  }
  parse_data(p, record, kClassicMaxData, true);
  parse_raw_dlc(p, record);
}

}  // namespace

CanLogError::CanLogError(const std::string& source, std::size_t line, const std::string& what)
    : std::runtime_error(source + ":" + std::to_string(line) + ": " + what), line_(line) {}

CanLogRecord parse_log_record(std::string_view line, std::size_t line_number,
                              const std::string& source) {
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) {
    line.remove_suffix(1);
  }
  LineParser p(line, line_number, source);
  CanLogRecord record;
  if (line.empty()) p.fail("blank line");

  if (p.take(kDropPrefix)) {
    record.kind = CanLogLineKind::kDropNote;
    record.dropped_frames = p.number("the dropped frame count", 10);
    if (!p.take(std::string_view(" CAN frame"))) p.fail("expected ' CAN frame' in a drop note");
    (void)p.take('s');
    if (!p.take(std::string_view(" on '"))) p.fail("expected \" on '<interface>'\" in a drop note");
    const std::size_t name_start = p.pos();
    const std::size_t name_end = line.find('\'', name_start);
    if (name_end == std::string_view::npos) p.fail("unterminated interface name in a drop note");
    record.iface = std::string(line.substr(name_start, name_end - name_start));
    p.set_pos(name_end + 1);
    if (!p.take(std::string_view(" socket (total drops "))) {
      p.fail("expected ' socket (total drops N)' in a drop note");
    }
    (void)p.number("the total drop count", 10);
    p.expect(')', "')' closing the drop note");
    if (!p.done()) p.fail("unexpected text after the drop note");
    return record;
  }

  p.expect('(', "'(' starting the timestamp (or a DROPCOUNT note)");
  const std::uint64_t sec = p.number("timestamp seconds", 12);
  if (sec > kMaxSeconds) p.fail("timestamp seconds out of range");
  p.expect('.', "'.' in the timestamp");
  std::size_t decimals = 0;
  const std::uint64_t fraction = p.number("timestamp decimals", 9, &decimals);
  if (decimals != 6 && decimals != 9) {
    p.fail("timestamp needs 6 decimals (or 9, candump -N)");
  }
  const std::uint64_t fraction_ns = decimals == 6 ? fraction * 1000 : fraction;
  record.timestamp_ns = static_cast<std::int64_t>(sec * 1'000'000'000ULL + fraction_ns);
  p.expect(')', "')' closing the timestamp");
  if (p.peek() != ' ') p.fail("expected a space after the timestamp");
  while (p.take(' ')) {
  }  // candump right-aligns interface names: several spaces before a short one
  const std::string_view iface = p.word();
  if (iface.empty() || iface.find('#') != std::string_view::npos) {
    p.fail("missing interface name");
  }
  record.iface = std::string(iface);
  if (!p.take(' ')) p.fail("expected a space after the interface name");
  parse_frame(p, record);
  if (p.done()) return record;
  if (!p.take(' ')) p.fail("unexpected character after the frame");
  if (p.take('R')) {
    record.direction = CanLogDirection::kReceived;
  } else if (p.take('T')) {
    record.direction = CanLogDirection::kTransmitted;
  } else {
    p.fail("expected ' R' or ' T' (candump -x) after the frame");
  }
  if (!p.done()) p.fail("unexpected text after the direction mark");
  return record;
}

bool to_classic_frame(const CanLogRecord& record, CanFrame& out) noexcept {
  if (record.kind != CanLogLineKind::kFrame || record.fd) return false;
  out = CanFrame{};
  out.id = record.id;
  out.len = record.len;
  out.extended = record.extended;
  out.rtr = record.rtr;
  out.error = record.error;
  std::copy_n(record.data.begin(), out.data.size(), out.data.begin());
  out.timestamp_ns = record.timestamp_ns;
  return true;
}

const char* to_string(CanLogFrameClass frame_class) noexcept {
  switch (frame_class) {
    case CanLogFrameClass::kClassic:
      return "classic";
    case CanLogFrameClass::kExtended:
      return "extended";
    case CanLogFrameClass::kRemote:
      return "rtr";
    case CanLogFrameClass::kFd:
      return "fd";
    case CanLogFrameClass::kError:
      return "error";
  }
  return "?";
}

CanLogFrameClass classify(const CanLogRecord& record) noexcept {
  if (record.error) return CanLogFrameClass::kError;
  if (record.fd) return CanLogFrameClass::kFd;
  if (record.rtr) return CanLogFrameClass::kRemote;
  return record.extended ? CanLogFrameClass::kExtended : CanLogFrameClass::kClassic;
}

std::uint64_t CanLogInterfaceCounts::total() const noexcept {
  std::uint64_t sum = 0;
  for (const std::uint64_t n : frames) sum += n;
  return sum;
}

CanLogSummary check_log_file(const std::string& path) {
  CanLogSummary summary;
  summary.path = path;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    summary.error = path + ": cannot open: " + std::strerror(errno);
    return summary;
  }
  std::string line;
  std::size_t number = 0;
  std::int64_t previous_ns = 0;
  while (std::getline(in, line)) {
    ++number;
    ++summary.lines;
    if (in.eof()) {  // no newline after it: the writer stopped mid-line
      summary.torn_tail = true;
      summary.torn_tail_bytes = line.size();
      break;
    }
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    CanLogRecord record;
    try {
      record = parse_log_record(line, number, path);
    } catch (const CanLogError& e) {
      summary.error = e.what();
      break;
    }
    CanLogInterfaceCounts& counts = summary.interfaces[record.iface];
    if (record.kind == CanLogLineKind::kDropNote) {
      ++summary.drop_notes;
      counts.dropped += record.dropped_frames;
      continue;
    }
    ++counts.frames[static_cast<std::size_t>(classify(record))];
    if (record.direction == CanLogDirection::kReceived) ++counts.received;
    if (record.direction == CanLogDirection::kTransmitted) ++counts.transmitted;
    const std::int64_t stamp = record.timestamp_ns;
    if (summary.frames == 0) {
      summary.first_stamp_ns = summary.min_stamp_ns = summary.max_stamp_ns = stamp;
    } else if (stamp < previous_ns) {
      ++summary.backward_steps;
      summary.largest_backward_step_ns =
          std::max(summary.largest_backward_step_ns, previous_ns - stamp);
      if (summary.first_backward_line == 0) summary.first_backward_line = number;
    }
    summary.min_stamp_ns = std::min(summary.min_stamp_ns, stamp);
    summary.max_stamp_ns = std::max(summary.max_stamp_ns, stamp);
    summary.last_stamp_ns = stamp;
    previous_ns = stamp;
    ++summary.frames;
  }
  if (summary.error.empty() && in.bad()) summary.error = path + ": read error";
  return summary;
}

namespace {

std::string seconds_text(std::int64_t ns) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%lld.%06lld", static_cast<long long>(ns / 1'000'000'000),
                static_cast<long long>((ns % 1'000'000'000) / 1000));
  return buf;
}

}  // namespace

std::string format_summary(const CanLogSummary& summary) {
  std::ostringstream out;
  out << summary.path << ": " << summary.frames << " frames on " << summary.interfaces.size()
      << " interface" << (summary.interfaces.size() == 1 ? "" : "s");
  if (summary.frames > 0) {
    out << ", first " << seconds_text(summary.first_stamp_ns) << ", last "
        << seconds_text(summary.last_stamp_ns);
  }
  out << "\n";
  for (const auto& [iface, counts] : summary.interfaces) {
    out << "  " << iface << ": " << counts.total() << " frames (";
    for (std::size_t k = 0; k < kCanLogFrameClassCount; ++k) {
      out << (k > 0 ? ", " : "") << to_string(static_cast<CanLogFrameClass>(k)) << " "
          << counts.frames[k];
    }
    out << ")";
    if (counts.received + counts.transmitted > 0) {
      out << ", received " << counts.received << ", sent " << counts.transmitted;
    }
    if (counts.dropped > 0) out << ", socket dropped " << counts.dropped;
    out << "\n";
  }
  if (summary.backward_steps == 0) {
    out << "timestamps never go backwards\n";
  } else {
    out << "timestamps go backwards " << summary.backward_steps << " times (largest step "
        << seconds_text(summary.largest_backward_step_ns) << " s, first at line "
        << summary.first_backward_line << ")\n";
  }
  if (summary.torn_tail) {
    out << "last line (" << summary.torn_tail_bytes << " bytes) has no newline: not counted\n";
  }
  out << (summary.ok() ? "ok" : "error: " + summary.error) << "\n";
  return out.str();
}

}  // namespace rhp::hal::can
