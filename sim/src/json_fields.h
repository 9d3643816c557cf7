#pragma once
// Checked reads of JSON fields for the sim's file formats (task and scene JSON): a missing
// field, a wrong type or a non-finite number throws std::invalid_argument naming the field and
// where it was read.

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace rhp::sim::json_fields {

template <typename T>
inline T field(const nlohmann::json& j, const char* name, const char* where) {
  if (!j.is_object()) throw std::invalid_argument(std::string(where) + ": must be a JSON object");
  const auto it = j.find(name);
  if (it == j.end())
    throw std::invalid_argument(std::string(where) + ": missing field '" + name + "'");
  try {
    return it->get<T>();
  } catch (const nlohmann::json::exception&) {
    throw std::invalid_argument(std::string(where) + ": field '" + name + "' has the wrong type");
  }
}

inline double finite_field(const nlohmann::json& j, const char* name, const char* where) {
  const double v = field<double>(j, name, where);
  if (!std::isfinite(v))
    throw std::invalid_argument(std::string(where) + ": field '" + name + "' is not finite");
  return v;
}

inline double positive_field(const nlohmann::json& j, const char* name, const char* where) {
  const double v = finite_field(j, name, where);
  if (v <= 0.0)
    throw std::invalid_argument(std::string(where) + ": field '" + name + "' must be > 0");
  return v;
}

}  // namespace rhp::sim::json_fields
