#pragma once
// A small CANopen object dictionary for the virtual arm's drive side: typed entries of up to
// 32 bits, access rights, PDO mappability, and write validation that answers with CiA 301 SDO
// abort codes. Not real-time (uses std::map); the virtual arm is a test double process.

#include <cstdint>
#include <functional>
#include <map>
#include <optional>

namespace rhp::hal::virtual_arm {

enum class Access : std::uint8_t { kRo, kRw, kWo, kConst };

struct OdEntry {
  std::uint32_t value = 0;
  std::uint32_t default_value = 0;
  std::uint8_t size = 4;  ///< bytes, 1..4
  Access access = Access::kRw;
  bool mappable = false;  ///< may appear in a PDO mapping
  bool is_signed = false;
  /// Extra validation for writes: returns an abort code, or 0 to accept.
  std::function<std::uint32_t(std::uint32_t value)> validate;
};

class ObjectDictionary {
 public:
  [[nodiscard]] static constexpr std::uint32_t key(std::uint16_t index, std::uint8_t sub) {
    return (static_cast<std::uint32_t>(index) << 8) | sub;
  }
  void add(std::uint16_t index, std::uint8_t sub, OdEntry entry);
  [[nodiscard]] const OdEntry* find(std::uint16_t index, std::uint8_t sub) const;
  [[nodiscard]] OdEntry* find(std::uint16_t index, std::uint8_t sub);
  [[nodiscard]] bool has_index(std::uint16_t index) const;

  /// SDO read: the value, or the abort code (object/sub-index missing, write-only).
  [[nodiscard]] std::uint32_t read(std::uint16_t index, std::uint8_t sub,
                                   std::uint32_t& abort_code) const;
  /// SDO write of `size` bytes (0 = not indicated). Returns 0 or an abort code.
  [[nodiscard]] std::uint32_t write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                    std::uint8_t size);

  /// Application access (no access checks): the device's own values such as position actual.
  [[nodiscard]] std::uint32_t get(std::uint16_t index, std::uint8_t sub = 0) const;
  void set(std::uint16_t index, std::uint8_t sub, std::uint32_t value);
  /// Restores defaults of all entries whose index is within [first, last].
  void reset_range(std::uint16_t first, std::uint16_t last);

 private:
  std::map<std::uint32_t, OdEntry> entries_;
};

}  // namespace rhp::hal::virtual_arm
