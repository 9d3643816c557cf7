#pragma once
// The processes cooperating on one `rhp` command: one process (the default), or the ranks of an
// `mpirun -np K rhp ...` job (mpi_process_group.h, linked into the `rhp` program only). Work that
// splits over processes (evaluation episodes, collection shards) asks `process_group()` for its
// share and exchanges results through the collective calls below; only the primary process (rank
// 0) prints, writes the summary files and shows progress.
//
// The collective calls must be made by every process of the group in the same order. Byte strings
// exchanged are built with ByteWriter and read with ByteReader: the raw bytes of each value, so
// doubles round-trip exactly between processes of one byte order.

#include <cstdint>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace rhp::app {

class ProcessGroup {
 public:
  virtual ~ProcessGroup() = default;
  /// This process's number, 0 .. size() - 1.
  [[nodiscard]] virtual int rank() const = 0;
  /// Processes in the group (>= 1).
  [[nodiscard]] virtual int size() const = 0;
  /// Processes of the group on this machine (>= 1): they share its cores.
  [[nodiscard]] virtual int local_size() const = 0;
  /// The process that prints and writes the results (rank 0).
  [[nodiscard]] bool primary() const { return rank() == 0; }
  /// Collective: every process passes its bytes; rank 0 returns all of them in rank order, the
  /// others return an empty vector. Throws std::runtime_error on a communication error.
  virtual std::vector<std::string> gather(const std::string& bytes) = 0;
  /// Collective: returns rank 0's `bytes` on every process (the others' argument is ignored).
  /// Throws std::runtime_error on a communication error.
  virtual std::string broadcast(const std::string& bytes) = 0;
  /// Collective: returns once every process has called it. Throws std::runtime_error on a
  /// communication error.
  virtual void barrier() = 0;
  /// Ends every process of the group now with exit code `code` (the caller reports why first).
  [[noreturn]] virtual void abort(int code) = 0;
};

/// The group of this process: one process (rank 0 of 1, no communication) unless `main` installed
/// another with install_process_group.
ProcessGroup& process_group();

/// Makes `group` the group of this process (before any command runs); nullptr restores the
/// single process and destroys the previous group (for MPI: MPI_Finalize).
void install_process_group(std::unique_ptr<ProcessGroup> group);

/// Worker threads for one process: `requested` if > 0, else this machine's cores divided among the
/// group's processes on it (at least 1).
int threads_per_process(int requested);

/// Appends values as their raw bytes; strings and vectors with a 64-bit length first.
class ByteWriter {
 public:
  template <typename T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>, "put() writes raw bytes");
    const auto* bytes = reinterpret_cast<const char*>(&value);
    bytes_.append(bytes, sizeof(T));
  }
  void put_string(const std::string& text) {
    put<std::uint64_t>(text.size());
    bytes_ += text;
  }
  template <typename T>
  void put_vector(const std::vector<T>& values) {
    put<std::uint64_t>(values.size());
    for (const T& v : values) put(v);
  }
  [[nodiscard]] const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

/// Reads what a ByteWriter wrote, in the same order. Throws std::runtime_error when the bytes end
/// early.
class ByteReader {
 public:
  explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
  template <typename T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>, "get() reads raw bytes");
    need(sizeof(T));
    T value;
    std::memcpy(&value, bytes_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return value;
  }
  std::string get_string() {
    const auto length = get<std::uint64_t>();
    need(length);
    std::string text = bytes_.substr(offset_, length);
    offset_ += length;
    return text;
  }
  template <typename T>
  std::vector<T> get_vector() {
    const auto count = get<std::uint64_t>();
    need(count * sizeof(T));
    std::vector<T> values;
    values.reserve(count);
    for (std::uint64_t i = 0; i < count; ++i) values.push_back(get<T>());
    return values;
  }
  /// An enum written as its int32 value, which must lie in [first, last]; otherwise throws
  /// std::runtime_error "<what> <value>".
  template <typename Enum>
  Enum get_enum(Enum first, Enum last, const std::string& what) {
    static_assert(std::is_enum_v<Enum>, "get_enum() reads an enum");
    const auto value = get<std::int32_t>();
    if (value < static_cast<std::int32_t>(first) || value > static_cast<std::int32_t>(last))
      throw std::runtime_error(what + " " + std::to_string(value));
    return static_cast<Enum>(value);
  }
  [[nodiscard]] bool at_end() const { return offset_ == bytes_.size(); }

 private:
  void need(std::uint64_t count) const {
    if (count > bytes_.size() - offset_)
      throw std::runtime_error("process exchange: message ends early (" +
                               std::to_string(bytes_.size()) + " bytes)");
  }
  const std::string& bytes_;
  std::size_t offset_ = 0;
};

}  // namespace rhp::app
