#pragma once
// Validated reading of YAML configuration.
//
// Contract: every value is checked when it is read. A missing required key, a value of the wrong
// type, a value outside its allowed range or an unknown key (a typo) throws ConfigError whose
// message names the source file, the full key path, the offending value, what is allowed, and
// the line in the file. Nothing is silently defaulted except keys that are documented as optional.

#include <yaml-cpp/yaml.h>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace rhp::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A view of one YAML mapping inside a configuration source. Cheap to copy.
class Reader {
 public:
  /// Parses a file. Throws ConfigError naming the file (and line/column on a syntax error).
  static Reader load_file(const std::string& path);
  /// Parses text; `source_name` is used in error messages instead of a file name.
  static Reader from_string(const std::string& text, const std::string& source_name);

  /// Required sub-mapping `key`.
  [[nodiscard]] Reader section(const std::string& key) const;
  /// Sub-mapping `key` if present, otherwise an empty mapping (all its reads take defaults).
  [[nodiscard]] Reader optional_section(const std::string& key) const;
  [[nodiscard]] bool has(const std::string& key) const;

  /// Optional number with default, checked against [min, max] (the default is not checked).
  [[nodiscard]] double number(const std::string& key, double fallback, double min,
                              double max) const;
  /// Required number in [min, max].
  [[nodiscard]] double required_number(const std::string& key, double min, double max) const;
  [[nodiscard]] int integer(const std::string& key, int fallback, int min, int max) const;
  [[nodiscard]] int required_integer(const std::string& key, int min, int max) const;
  [[nodiscard]] bool boolean(const std::string& key, bool fallback) const;
  /// Optional string that must be one of `allowed`.
  [[nodiscard]] std::string choice(const std::string& key, const std::string& fallback,
                                   const std::vector<std::string>& allowed) const;
  [[nodiscard]] std::string text(const std::string& key, const std::string& fallback) const;
  /// Optional sequence of numbers; each element checked against [min, max]; `count` (if > 0) is
  /// the required length.
  [[nodiscard]] std::vector<double> numbers(const std::string& key,
                                            const std::vector<double>& fallback, double min,
                                            double max, std::size_t count = 0) const;
  /// Sequence of mappings under `key` (empty if absent).
  [[nodiscard]] std::vector<Reader> sequence(const std::string& key) const;

  /// Throws if this mapping holds a key not in `known` (catches typos such as `step_ms` for
  /// `step_s`).
  void reject_unknown_keys(const std::vector<std::string>& known) const;

  /// Full dotted path of this mapping, e.g. "world.gripper".
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] const std::string& source() const { return *source_; }

  /// Builds a ConfigError for `key` of this mapping: "<source>:<line>: <path.key>: <what>".
  [[nodiscard]] ConfigError error(const std::string& key, const std::string& what) const;

 private:
  Reader(YAML::Node node, std::string path, std::shared_ptr<const std::string> source);
  [[nodiscard]] std::string key_path(const std::string& key) const;
  [[nodiscard]] YAML::Node get(const std::string& key) const;
  [[nodiscard]] double parse_number(const YAML::Node& value, const std::string& key) const;

  YAML::Node node_;
  std::string path_;
  std::shared_ptr<const std::string> source_;
};

/// Directory of the YAML files shipped with rhp (the source tree's `config/`).
std::string default_config_dir();

}  // namespace rhp::config
