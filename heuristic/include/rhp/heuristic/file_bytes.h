#pragma once
// Whole-file reads for the heuristic's binary formats (demonstrations, models): one place that
// opens, sizes, bounds and reads a file, so every format refuses the same failures the same way.

#include <cstdint>
#include <string>

namespace rhp::heuristic {

/// The bytes of `path`. On failure returns false and says why in `reason` (cannot be opened,
/// not a regular file, larger than `max_bytes`, read error); `kind` names the format in the
/// size refusal ("demonstration file", "model file").
[[nodiscard]] bool read_file_bytes(const std::string& path, std::uint64_t max_bytes,
                                   const char* kind, std::string& content, std::string& reason);

}  // namespace rhp::heuristic
