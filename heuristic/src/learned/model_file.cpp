#include "rhp/heuristic/learned/model_file.h"

#include <ATen/core/grad_mode.h>
#include <torch/serialize/archive.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rhp/heuristic/file_bytes.h"

namespace rhp::heuristic {
namespace {

constexpr char kMagic[] = "rhp-model";
/// Larger files are refused before they are read (the default network is about 1 MB).
constexpr std::uint64_t kMaxFileBytes = 1ULL << 30;

std::uint64_t fnv1a64(const std::string& a, const std::string& b) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const std::string* s : {&a, &b}) {
    for (unsigned char c : *s) {
      h ^= c;
      h *= 0x100000001b3ULL;
    }
  }
  return h;
}

std::string hex16(std::uint64_t v) {
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(v));
  return buffer;
}

[[noreturn]] void fail(const std::string& path, const std::string& reason) {
  throw ModelFileError("model file '" + path + "': " + reason);
}

std::string shape_text(const torch::Tensor& t) {
  std::string out;
  for (std::int64_t s : t.sizes()) out += (out.empty() ? "" : "x") + std::to_string(s);
  return "[" + out + "]";
}

}  // namespace

void save_model(const Model& model, const std::string& path) {
  validate(model.info);
  const std::string metadata = nlohmann::json(model.info).dump(2);
  std::ostringstream weight_stream;
  {
    torch::serialize::OutputArchive archive;
    model.net->save(archive);
    archive.save_to(weight_stream);
  }
  const std::string weights = weight_stream.str();
  const std::string header =
      std::string(kMagic) + "\n" + std::to_string(ModelInfo::kFormatVersion) + " " +
      std::to_string(metadata.size()) + " " + std::to_string(weights.size()) + " " +
      hex16(fnv1a64(metadata, weights)) + "\n";
  const std::string temporary = path + ".partial";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) fail(path, "cannot open '" + temporary + "' for writing");
    out << header << metadata << weights;
    out.flush();
    if (!out) fail(path, "writing '" + temporary + "' failed");
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    std::remove(temporary.c_str());
    fail(path, "cannot rename '" + temporary + "' into place");
  }
}

Model load_model(const std::string& path) {
  std::string content;
  std::string reason;
  if (!read_file_bytes(path, kMaxFileBytes, "model file", content, reason)) fail(path, reason);
  const auto file_bytes = static_cast<std::uint64_t>(content.size());

  const std::size_t magic_end = content.find('\n');
  if (magic_end == std::string::npos || content.compare(0, magic_end, kMagic) != 0)
    fail(path, "not a model file (the first line is not '" + std::string(kMagic) + "')");
  const std::size_t header_end = content.find('\n', magic_end + 1);
  if (header_end == std::string::npos)
    fail(path,
         "truncated: the file ends inside its header (" + std::to_string(file_bytes) + " bytes)");
  std::istringstream header(content.substr(magic_end + 1, header_end - magic_end - 1));
  int version = 0;
  std::uint64_t metadata_bytes = 0;
  std::uint64_t weight_bytes = 0;
  std::string checksum;
  if (!(header >> version >> metadata_bytes >> weight_bytes >> checksum) || checksum.size() != 16)
    fail(path, "malformed header line '" +
                   content.substr(magic_end + 1, header_end - magic_end - 1) + "'");
  if (version != ModelInfo::kFormatVersion)
    fail(path, "format version " + std::to_string(version) + ", this build reads version " +
                   std::to_string(ModelInfo::kFormatVersion));
  const std::uint64_t body_offset = header_end + 1;
  if (metadata_bytes > kMaxFileBytes || weight_bytes > kMaxFileBytes)
    fail(path, "malformed header: section sizes out of range");
  const std::uint64_t expected_bytes = body_offset + metadata_bytes + weight_bytes;
  if (file_bytes < expected_bytes)
    fail(path, "truncated: " + std::to_string(file_bytes) + " bytes, its header promises " +
                   std::to_string(expected_bytes));
  if (file_bytes > expected_bytes)
    fail(path, std::to_string(file_bytes - expected_bytes) +
                   " unexpected bytes after the weights (at byte offset " +
                   std::to_string(expected_bytes) + ")");
  const std::string metadata = content.substr(body_offset, metadata_bytes);
  const std::string weights = content.substr(body_offset + metadata_bytes, weight_bytes);
  if (hex16(fnv1a64(metadata, weights)) != checksum)
    fail(path, "corrupt: checksum " + hex16(fnv1a64(metadata, weights)) + " of its contents, " +
                   checksum + " in its header");

  ModelInfo info;
  try {
    nlohmann::json::parse(metadata).get_to(info);
  } catch (const std::exception& e) {
    fail(path, std::string("metadata: ") + e.what());
  }

  Model model{info, PolicyValueNet(info, 0)};
  // Archive loading replaces tensors wholesale, shape included: compare against the metadata's
  // network after loading.
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> shapes;
  for (const auto& item : model.net->named_parameters())
    shapes.emplace_back(item.key(), item.value().sizes().vec());
  try {
    std::istringstream weight_stream(weights);
    torch::serialize::InputArchive archive;
    archive.load_from(weight_stream);
    at::NoGradGuard no_grad;
    model.net->load(archive);
  } catch (const std::exception& e) {
    fail(path, std::string("weights: ") + e.what());
  }
  const auto loaded = model.net->named_parameters();
  for (const auto& [name, shape] : shapes) {
    const torch::Tensor* t = loaded.find(name);
    if (t == nullptr) fail(path, "weights: parameter '" + name + "' is missing");
    if (t->sizes().vec() != shape)
      fail(path, "weights: parameter '" + name + "' has shape " + shape_text(*t) +
                     ", the metadata's network needs " +
                     shape_text(torch::empty(shape, torch::kFloat32)));
  }
  return model;
}

Model load_model(const std::string& path, const ModelRequirements& running) {
  Model model = load_model(path);
  check_model_matches(model.info, running, path);
  return model;
}

}  // namespace rhp::heuristic
