#include "rhp/heuristic/file_bytes.h"

#include <fstream>

namespace rhp::heuristic {

bool read_file_bytes(const std::string& path, std::uint64_t max_bytes, const char* kind,
                     std::string& content, std::string& reason) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) {
    reason = "cannot be opened for reading";
    return false;
  }
  const std::streamoff end = in.tellg();
  if (end < 0) {
    reason = "cannot be read (not a regular file?)";
    return false;
  }
  const auto file_bytes = static_cast<std::uint64_t>(end);
  if (file_bytes > max_bytes) {
    reason = std::to_string(file_bytes) + " bytes is larger than any " + kind;
    return false;
  }
  in.seekg(0);
  content.assign(file_bytes, '\0');
  if (!in.read(content.data(), static_cast<std::streamsize>(file_bytes))) {
    reason = "reading failed";
    return false;
  }
  return true;
}

}  // namespace rhp::heuristic
