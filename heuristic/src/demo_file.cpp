#include "rhp/heuristic/demo_file.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "rhp/heuristic/file_bytes.h"

namespace rhp::heuristic {
namespace {

constexpr char kMagic[8] = {'R', 'H', 'P', 'D', 'E', 'M', 'O', '\n'};
constexpr std::uint32_t kRecordMagic = 0x43455244U;  // "DREC" little-endian
constexpr std::size_t kHeaderBytes = 32;
constexpr std::size_t kRecordHeaderBytes = 24;
/// Larger files are refused before they are read.
constexpr std::uint64_t kMaxFileBytes = 1ULL << 34;
/// Bounds that a sane record never exceeds; larger counts mean corruption.
constexpr std::uint32_t kMaxSteps = 100000;
constexpr std::uint32_t kMaxObjects = 1000;
constexpr std::uint32_t kMaxText = 1U << 24;

std::uint64_t fnv1a64(const char* data, std::size_t size) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (std::size_t i = 0; i < size; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 0x100000001b3ULL;
  }
  return h;
}

// ---- Encoding ------------------------------------------------------------------------------

class Writer {
 public:
  void u8(std::uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) u8(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) u8(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
  void f64(double v) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, &v, sizeof bits);
    u64(bits);
  }
  void boolean(bool v) { u8(v ? 1 : 0); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    out_ += s;
  }
  void bytes(const std::string& s) { out_ += s; }
  std::string& data() { return out_; }

 private:
  std::string out_;
};

void write_scene(Writer& w, const sim::SceneState& s) {
  for (double v : {s.table_size_x, s.table_size_y, s.region_x, s.region_y, s.region_radius,
                   s.finger_length, s.finger_width, s.jaw_open_gap})
    w.f64(v);
  w.f64(s.gripper.x);
  w.f64(s.gripper.y);
  w.f64(s.gripper.yaw);
  w.f64(s.gripper.jaw_gap);
  w.boolean(s.gripper.jaw_closed);
  w.i32(s.gripper.grasped);
  w.u32(static_cast<std::uint32_t>(s.objects.size()));
  for (const sim::SceneObject& o : s.objects) {
    w.u8(o.shape == sim::ShapeKind::kCylinder ? 1 : 0);
    for (double v : {o.size_x, o.size_y, o.height, o.x, o.y, o.z, o.yaw}) w.f64(v);
    w.boolean(o.is_target);
    w.boolean(o.dropped);
  }
}

std::uint8_t jaw_code(sim::JawCommand jaw) {
  return jaw == sim::JawCommand::kOpen ? 1 : (jaw == sim::JawCommand::kClose ? 2 : 0);
}

std::string encode_payload(const Demonstration& d) {
  Writer w;
  w.u64(d.task_seed);
  w.i32(d.task_index);
  w.boolean(d.solved);
  w.i32(d.expansions);
  w.f64(d.planning_s);
  w.str(sim::task_to_json_text(d.task));
  w.u32(static_cast<std::uint32_t>(d.steps.size()));
  for (const DemoStep& s : d.steps) {
    write_scene(w, s.state);
    w.f64(s.action.dx);
    w.f64(s.action.dy);
    w.f64(s.action.dyaw);
    w.u8(jaw_code(s.action.jaw));
    w.i32(s.primitive);
    for (double v : s.vector) w.f64(v);
    w.f64(s.reward);
    w.f64(s.return_to_go);
  }
  write_scene(w, d.final_state);
  return std::move(w.data());
}

// ---- Decoding ------------------------------------------------------------------------------

/// Thrown inside decoding; turned into a DemoFileError with the file and record.
struct DecodeError {
  std::string what;
};

class Reader {
 public:
  Reader(const char* data, std::size_t size) : data_(data), size_(size) {}
  std::uint8_t u8() {
    need(1);
    return static_cast<std::uint8_t>(data_[pos_++]);
  }
  std::uint32_t u32() {
    need(4);
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i)
      v |= static_cast<std::uint32_t>(static_cast<unsigned char>(data_[pos_++])) << (8 * i);
    return v;
  }
  std::uint64_t u64() {
    need(8);
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i)
      v |= static_cast<std::uint64_t>(static_cast<unsigned char>(data_[pos_++])) << (8 * i);
    return v;
  }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  double f64() {
    const std::uint64_t bits = u64();
    double v = 0.0;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  bool boolean() {
    const std::uint8_t v = u8();
    if (v > 1) throw DecodeError{"boolean byte " + std::to_string(v) + " is not 0 or 1"};
    return v == 1;
  }
  std::string str() {
    const std::uint32_t n = u32();
    if (n > kMaxText) throw DecodeError{"text of " + std::to_string(n) + " bytes"};
    need(n);
    std::string s(data_ + pos_, n);
    pos_ += n;
    return s;
  }
  [[nodiscard]] std::size_t remaining() const { return size_ - pos_; }
  [[nodiscard]] std::size_t position() const { return pos_; }

 private:
  void need(std::size_t n) const {
    if (size_ - pos_ < n)
      throw DecodeError{"payload ends early at payload byte " + std::to_string(pos_)};
  }
  const char* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

sim::SceneState read_scene(Reader& r) {
  sim::SceneState s;
  for (double* v : {&s.table_size_x, &s.table_size_y, &s.region_x, &s.region_y, &s.region_radius,
                    &s.finger_length, &s.finger_width, &s.jaw_open_gap})
    *v = r.f64();
  s.gripper.x = r.f64();
  s.gripper.y = r.f64();
  s.gripper.yaw = r.f64();
  s.gripper.jaw_gap = r.f64();
  s.gripper.jaw_closed = r.boolean();
  s.gripper.grasped = r.i32();
  const std::uint32_t count = r.u32();
  if (count == 0 || count > kMaxObjects)
    throw DecodeError{"scene with " + std::to_string(count) + " objects"};
  if (s.gripper.grasped < -1 || s.gripper.grasped >= static_cast<int>(count))
    throw DecodeError{"grasped object index " + std::to_string(s.gripper.grasped)};
  s.objects.resize(count);
  for (sim::SceneObject& o : s.objects) {
    const std::uint8_t shape = r.u8();
    if (shape > 1) throw DecodeError{"shape code " + std::to_string(shape)};
    o.shape = shape == 1 ? sim::ShapeKind::kCylinder : sim::ShapeKind::kBox;
    for (double* v : {&o.size_x, &o.size_y, &o.height, &o.x, &o.y, &o.z, &o.yaw}) *v = r.f64();
    o.is_target = r.boolean();
    o.dropped = r.boolean();
  }
  return s;
}

Demonstration decode_payload(Reader& r, const DemoFileInfo& info) {
  Demonstration d;
  d.task_seed = r.u64();
  d.task_index = r.i32();
  d.solved = r.boolean();
  d.expansions = r.i32();
  d.planning_s = r.f64();
  try {
    d.task = sim::task_from_json_text(r.str());
  } catch (const std::invalid_argument& e) {
    throw DecodeError{std::string("task JSON: ") + e.what()};
  }
  const std::uint32_t steps = r.u32();
  if (steps > kMaxSteps) throw DecodeError{std::to_string(steps) + " steps"};
  d.steps.resize(steps);
  for (DemoStep& s : d.steps) {
    s.state = read_scene(r);
    s.action.dx = r.f64();
    s.action.dy = r.f64();
    s.action.dyaw = r.f64();
    const std::uint8_t jaw = r.u8();
    if (jaw > 2) throw DecodeError{"jaw code " + std::to_string(jaw)};
    s.action.jaw = jaw == 1 ? sim::JawCommand::kOpen
                            : (jaw == 2 ? sim::JawCommand::kClose : sim::JawCommand::kKeep);
    s.primitive = r.i32();
    const bool discrete = info.action_space == sim::ActionSpaceKind::kDiscrete;
    if (discrete ? (s.primitive < 0 || s.primitive >= info.primitive_count) : s.primitive != -1)
      throw DecodeError{"primitive " + std::to_string(s.primitive) + " in a " +
                        sim::to_string(info.action_space) + " file"};
    for (double& v : s.vector) v = r.f64();
    s.reward = r.f64();
    s.return_to_go = r.f64();
  }
  d.final_state = read_scene(r);
  if (r.remaining() != 0)
    throw DecodeError{std::to_string(r.remaining()) + " bytes left over after the record"};
  return d;
}

[[noreturn]] void fail(const std::string& path, const std::string& reason) {
  throw DemoFileError("demonstration file '" + path + "': " + reason);
}

}  // namespace

void write_demo_file(const std::string& path, const DemoFileInfo& info,
                     const std::vector<Demonstration>& demos) {
  Writer w;
  w.bytes(std::string(kMagic, sizeof kMagic));
  w.u32(kDemoFormatVersion);
  w.u32(info.action_space == sim::ActionSpaceKind::kContinuous ? 1 : 0);
  w.u32(static_cast<std::uint32_t>(info.primitive_count));
  w.u32(static_cast<std::uint32_t>(demos.size()));
  w.f64(info.discount);
  for (std::size_t i = 0; i < demos.size(); ++i) {
    const std::string payload = encode_payload(demos[i]);
    w.u32(kRecordMagic);
    w.u32(static_cast<std::uint32_t>(i));
    w.u64(payload.size());
    w.u64(fnv1a64(payload.data(), payload.size()));
    w.bytes(payload);
  }
  const std::string temporary = path + ".part";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) fail(path, "cannot open '" + temporary + "' for writing");
    out.write(w.data().data(), static_cast<std::streamsize>(w.data().size()));
    out.flush();
    if (!out) fail(path, "writing '" + temporary + "' failed");
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    std::remove(temporary.c_str());
    fail(path, "cannot rename '" + temporary + "' into place");
  }
}

std::vector<Demonstration> read_demo_file(const std::string& path, const DemoFileInfo& expected,
                                          DemoFileInfo* found) {
  std::string content;
  std::string reason;
  if (!read_file_bytes(path, kMaxFileBytes, "demonstration file", content, reason))
    fail(path, reason);
  const auto file_bytes = static_cast<std::uint64_t>(content.size());

  if (file_bytes < kHeaderBytes) {
    if (file_bytes >= sizeof kMagic &&
        content.compare(0, sizeof kMagic, kMagic, sizeof kMagic) != 0)
      fail(path, "not a demonstration file (wrong magic)");
    fail(path, "truncated: " + std::to_string(file_bytes) + " bytes, shorter than the " +
                   std::to_string(kHeaderBytes) + "-byte file header");
  }
  if (content.compare(0, sizeof kMagic, kMagic, sizeof kMagic) != 0)
    fail(path, "not a demonstration file (wrong magic)");
  Reader header(content.data() + sizeof kMagic, kHeaderBytes - sizeof kMagic);
  const std::uint32_t version = header.u32();
  if (version != kDemoFormatVersion)
    fail(path, "format version " + std::to_string(version) + ", this build reads version " +
                   std::to_string(kDemoFormatVersion));
  const std::uint32_t space_code = header.u32();
  if (space_code > 1) fail(path, "action space code " + std::to_string(space_code) + " at byte 12");
  DemoFileInfo info;
  info.action_space =
      space_code == 1 ? sim::ActionSpaceKind::kContinuous : sim::ActionSpaceKind::kDiscrete;
  info.primitive_count = static_cast<int>(header.u32());
  const std::uint32_t records = header.u32();
  info.discount = header.f64();
  if (info.action_space != expected.action_space)
    fail(path, std::string("holds ") + sim::to_string(info.action_space) +
                   " demonstrations, expected " + sim::to_string(expected.action_space));
  if (info.primitive_count != expected.primitive_count)
    fail(path, "its discrete space has " + std::to_string(info.primitive_count) +
                   " primitives, the running one " + std::to_string(expected.primitive_count));
  if (found != nullptr) *found = info;

  std::vector<Demonstration> demos;
  std::size_t offset = kHeaderBytes;
  for (std::uint32_t index = 0; index < records; ++index) {
    const std::string where =
        "record " + std::to_string(index) + " at byte offset " + std::to_string(offset);
    if (file_bytes - offset < kRecordHeaderBytes)
      fail(path, "truncated: " + where + " ends inside its record header (file of " +
                     std::to_string(file_bytes) + " bytes, header promises " +
                     std::to_string(records) + " records)");
    Reader rh(content.data() + offset, kRecordHeaderBytes);
    const std::uint32_t magic = rh.u32();
    const std::uint32_t stored_index = rh.u32();
    const std::uint64_t payload_bytes = rh.u64();
    const std::uint64_t checksum = rh.u64();
    if (magic != kRecordMagic) fail(path, "corrupt: " + where + " does not start a record");
    if (stored_index != index)
      fail(path, "corrupt: " + where + " says it is record " + std::to_string(stored_index));
    const std::size_t payload_at = offset + kRecordHeaderBytes;
    if (payload_bytes > file_bytes - payload_at)
      fail(path, "truncated: " + where + " needs " + std::to_string(payload_bytes) +
                     " payload bytes, the file has " + std::to_string(file_bytes - payload_at) +
                     " left");
    const auto size = static_cast<std::size_t>(payload_bytes);
    if (fnv1a64(content.data() + payload_at, size) != checksum)
      fail(path, "corrupt: " + where + " fails its checksum");
    Reader payload(content.data() + payload_at, size);
    try {
      demos.push_back(decode_payload(payload, info));
    } catch (const DecodeError& e) {
      fail(path, "corrupt: " + where + ": " + e.what);
    }
    offset = payload_at + size;
  }
  if (offset != file_bytes)
    fail(path, std::to_string(file_bytes - offset) + " unexpected bytes at byte offset " +
                   std::to_string(offset) + " after the last of " + std::to_string(records) +
                   " records");
  return demos;
}

std::vector<std::string> list_demo_files(const std::string& directory) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(directory, ec)) {
    if (!entry.is_regular_file()) continue;
    if (entry.path().extension() == ".rhpdemo") out.push_back(entry.path().string());
  }
  if (ec) throw DemoFileError("demonstration directory '" + directory + "': " + ec.message());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace rhp::heuristic
