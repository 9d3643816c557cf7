#include "rhp/config/reader.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

namespace rhp::config {
namespace {

std::string format_number(double v) {
  std::ostringstream out;
  out.precision(10);
  out << v;
  return out.str();
}

std::string range_text(double min, double max) {
  return "[" + format_number(min) + ", " + format_number(max) + "]";
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& item : items) {
    if (!out.empty()) out += ", ";
    out += item;
  }
  return out;
}

}  // namespace

Reader::Reader(YAML::Node node, std::string path, std::shared_ptr<const std::string> source)
    : node_(std::move(node)), path_(std::move(path)), source_(std::move(source)) {}

Reader Reader::load_file(const std::string& path) {
  auto source = std::make_shared<const std::string>(path);
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path + ": cannot open configuration file");
  } catch (const YAML::ParserException& e) {
    throw ConfigError(path + ":" + std::to_string(e.mark.line + 1) + ":" +
                      std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg);
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(path + ": top level must be a mapping");
  return Reader(root, "", source);
}

Reader Reader::from_string(const std::string& text, const std::string& source_name) {
  auto source = std::make_shared<const std::string>(source_name);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(source_name + ":" + std::to_string(e.mark.line + 1) + ":" +
                      std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg);
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(source_name + ": top level must be a mapping");
  return Reader(root, "", source);
}

std::string Reader::key_path(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

ConfigError Reader::error(const std::string& key, const std::string& what) const {
  std::string where = *source_;
  YAML::Node value = node_.IsMap() ? node_[key] : YAML::Node();
  const YAML::Mark mark = value.IsDefined() ? value.Mark() : node_.Mark();
  if (mark.line >= 0) where += ":" + std::to_string(mark.line + 1);
  return ConfigError(where + ": " + key_path(key) + ": " + what);
}

YAML::Node Reader::get(const std::string& key) const {
  if (!node_.IsMap()) return YAML::Node();
  // yaml-cpp's operator[] on a const node does not insert.
  const YAML::Node& const_node = node_;
  return const_node[key];
}

bool Reader::has(const std::string& key) const {
  return get(key).IsDefined();
}

Reader Reader::section(const std::string& key) const {
  YAML::Node value = get(key);
  if (!value.IsDefined()) throw error(key, "required section is missing");
  if (!value.IsMap()) throw error(key, "must be a mapping");
  return Reader(value, key_path(key), source_);
}

Reader Reader::optional_section(const std::string& key) const {
  YAML::Node value = get(key);
  if (!value.IsDefined() || value.IsNull())
    return Reader(YAML::Node(YAML::NodeType::Map), key_path(key), source_);
  if (!value.IsMap()) throw error(key, "must be a mapping");
  return Reader(value, key_path(key), source_);
}

double Reader::parse_number(const YAML::Node& value, const std::string& key) const {
  if (!value.IsScalar()) throw error(key, "must be a number");
  const std::string text = value.Scalar();
  char* end = nullptr;
  const double parsed = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size())
    throw error(key, "value '" + text + "' is not a number");
  if (!std::isfinite(parsed)) throw error(key, "value '" + text + "' is not finite");
  return parsed;
}

double Reader::required_number(const std::string& key, double min, double max) const {
  YAML::Node value = get(key);
  if (!value.IsDefined())
    throw error(key, "required key is missing (allowed range " + range_text(min, max) + ")");
  const double parsed = parse_number(value, key);
  if (parsed < min || parsed > max)
    throw error(key, "value " + value.Scalar() + " is out of range " + range_text(min, max));
  return parsed;
}

double Reader::number(const std::string& key, double fallback, double min, double max) const {
  return has(key) ? required_number(key, min, max) : fallback;
}

int Reader::required_integer(const std::string& key, int min, int max) const {
  YAML::Node value = get(key);
  if (!value.IsDefined())
    throw error(key, "required key is missing (allowed range " + range_text(min, max) + ")");
  const double parsed = parse_number(value, key);
  if (std::floor(parsed) != parsed)
    throw error(key, "value " + value.Scalar() + " is not an integer");
  if (parsed < min || parsed > max)
    throw error(key, "value " + value.Scalar() + " is out of range " + range_text(min, max));
  return static_cast<int>(parsed);
}

int Reader::integer(const std::string& key, int fallback, int min, int max) const {
  return has(key) ? required_integer(key, min, max) : fallback;
}

bool Reader::boolean(const std::string& key, bool fallback) const {
  YAML::Node value = get(key);
  if (!value.IsDefined()) return fallback;
  bool parsed = false;
  if (!value.IsScalar() || !YAML::convert<bool>::decode(value, parsed))
    throw error(key, "value '" + (value.IsScalar() ? value.Scalar() : std::string("<node>")) +
                         "' is not a boolean (true or false)");
  return parsed;
}

std::string Reader::text(const std::string& key, const std::string& fallback) const {
  YAML::Node value = get(key);
  if (!value.IsDefined()) return fallback;
  if (!value.IsScalar()) throw error(key, "must be a string");
  return value.Scalar();
}

std::string Reader::choice(const std::string& key, const std::string& fallback,
                           const std::vector<std::string>& allowed) const {
  const std::string value = text(key, fallback);
  if (std::find(allowed.begin(), allowed.end(), value) == allowed.end())
    throw error(key, "value '" + value + "' is not one of: " + join(allowed));
  return value;
}

std::vector<double> Reader::numbers(const std::string& key, const std::vector<double>& fallback,
                                    double min, double max, std::size_t count) const {
  YAML::Node value = get(key);
  if (!value.IsDefined()) return fallback;
  if (!value.IsSequence()) throw error(key, "must be a sequence of numbers");
  if (count > 0 && value.size() != count)
    throw error(key, "must hold exactly " + std::to_string(count) + " numbers, holds " +
                         std::to_string(value.size()));
  std::vector<double> out;
  for (std::size_t i = 0; i < value.size(); ++i) {
    const std::string item_key = key + "[" + std::to_string(i) + "]";
    const double parsed = parse_number(value[i], key);
    if (parsed < min || parsed > max)
      throw error(
          key, item_key + " = " + value[i].Scalar() + " is out of range " + range_text(min, max));
    out.push_back(parsed);
  }
  return out;
}

std::vector<Reader> Reader::sequence(const std::string& key) const {
  YAML::Node value = get(key);
  std::vector<Reader> out;
  if (!value.IsDefined() || value.IsNull()) return out;
  if (!value.IsSequence()) throw error(key, "must be a sequence");
  for (std::size_t i = 0; i < value.size(); ++i) {
    if (!value[i].IsMap()) throw error(key, "element " + std::to_string(i) + " must be a mapping");
    out.push_back(Reader(value[i], key_path(key) + "[" + std::to_string(i) + "]", source_));
  }
  return out;
}

void Reader::reject_unknown_keys(const std::vector<std::string>& known) const {
  if (!node_.IsMap()) return;
  for (const auto& entry : node_) {
    const std::string key = entry.first.as<std::string>();
    if (std::find(known.begin(), known.end(), key) == known.end())
      throw error(key, "unknown key (known keys: " + join(known) + ")");
  }
}

std::string default_config_dir() {
  if (const char* env = std::getenv("RHP_CONFIG_DIR"); env != nullptr && *env != '\0') return env;
  return RHP_CONFIG_DIR;
}

}  // namespace rhp::config
