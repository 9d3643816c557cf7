#include "rhp/hal/virtual_arm/object_dictionary.h"

#include "rhp/hal/canopen/codec.h"

namespace rhp::hal::virtual_arm {

using namespace rhp::hal::canopen;

void ObjectDictionary::add(std::uint16_t index, std::uint8_t sub, OdEntry entry) {
  entry.default_value = entry.value;
  entries_[key(index, sub)] = std::move(entry);
}

const OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) const {
  const auto it = entries_.find(key(index, sub));
  return it == entries_.end() ? nullptr : &it->second;
}

OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) {
  const auto it = entries_.find(key(index, sub));
  return it == entries_.end() ? nullptr : &it->second;
}

bool ObjectDictionary::has_index(std::uint16_t index) const {
  const auto it = entries_.lower_bound(key(index, 0));
  return it != entries_.end() && (it->first >> 8) == index;
}

std::uint32_t ObjectDictionary::read(std::uint16_t index, std::uint8_t sub,
                                     std::uint32_t& abort_code) const {
  abort_code = 0;
  const OdEntry* e = find(index, sub);
  if (e == nullptr) {
    abort_code = has_index(index) ? kAbortNoSubindex : kAbortNoObject;
    return 0;
  }
  if (e->access == Access::kWo) {
    abort_code = kAbortWriteOnly;
    return 0;
  }
  return e->value;
}

std::uint32_t ObjectDictionary::write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                      std::uint8_t size) {
  OdEntry* e = find(index, sub);
  if (e == nullptr) return has_index(index) ? kAbortNoSubindex : kAbortNoObject;
  if (e->access == Access::kRo || e->access == Access::kConst) return kAbortReadOnly;
  if (size != 0 && size != e->size) return kAbortLength;
  if (e->size < 4) value &= (1U << (8U * e->size)) - 1U;
  if (e->validate) {
    if (const std::uint32_t abort = e->validate(value); abort != 0) return abort;
  }
  e->value = value;
  return 0;
}

std::uint32_t ObjectDictionary::get(std::uint16_t index, std::uint8_t sub) const {
  const OdEntry* e = find(index, sub);
  return e == nullptr ? 0 : e->value;
}

void ObjectDictionary::set(std::uint16_t index, std::uint8_t sub, std::uint32_t value) {
  if (OdEntry* e = find(index, sub)) e->value = value;
}

void ObjectDictionary::reset_range(std::uint16_t first, std::uint16_t last) {
  for (auto& [k, e] : entries_) {
    const auto index = static_cast<std::uint16_t>(k >> 8);
    if (index >= first && index <= last) e.value = e.default_value;
  }
}

}  // namespace rhp::hal::virtual_arm
