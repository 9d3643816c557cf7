#pragma once
// (includes libtorch) Model files: a network's weights and its metadata in one file.
//
// Layout (format version 1), all text lines end in '\n':
//   line 1   "rhp-model"
//   line 2   "<format version> <metadata bytes> <weights bytes> <checksum>": decimal integers
//            and the FNV-1a 64-bit hash of metadata and weights as 16 lowercase hex digits
//   metadata ModelInfo as JSON (model_info.h), exactly <metadata bytes> bytes
//   weights  the network's parameters as a libtorch archive (torch::serialize::OutputArchive),
//            exactly <weights bytes> bytes, ending the file
// A file that is missing, shorter or longer than its header says, fails the checksum, holds
// another format version, malformed metadata, or weights that do not fit the metadata's network
// is refused with ModelFileError naming the file and the reason.

#include <string>

#include "rhp/heuristic/learned/network.h"

namespace rhp::heuristic {

/// Writes `model` to `path` through a temporary file renamed into place, so a reader never sees
/// a partial file. Throws ModelFileError naming the file if it cannot be written.
void save_model(const Model& model, const std::string& path);

/// Reads a model file; throws ModelFileError (see above).
Model load_model(const std::string& path);
/// Reads a model file and checks it against the running configuration: throws ModelFileError,
/// or ModelMismatchError naming every differing key with the expected and the found value.
Model load_model(const std::string& path, const ModelRequirements& running);

}  // namespace rhp::heuristic
