#pragma once
// Helpers for the session recording tests: a fresh temporary session path, file surgery.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace rhp::recording::testing {

/// A path for a session directory that does not exist yet, removed (with its parent) at scope
/// exit.
class TempSessionDir {
 public:
  TempSessionDir() {
    std::string pattern = ::testing::TempDir() + "/rhp_session_XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) ADD_FAILURE() << "mkdtemp failed";
    parent_ = pattern;
    path_ = parent_ + "/session";
  }
  ~TempSessionDir() {
    std::error_code ignored;
    std::filesystem::remove_all(parent_, ignored);
  }
  TempSessionDir(const TempSessionDir&) = delete;
  TempSessionDir& operator=(const TempSessionDir&) = delete;
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string parent_;
  std::string path_;
};

inline std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

}  // namespace rhp::recording::testing
