#include "rhp/heuristic/learned/model_info.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace rhp::heuristic {

bool NetworkConfig::operator==(const NetworkConfig& other) const {
  return conv_channels == other.conv_channels && conv_kernel == other.conv_kernel &&
         trunk_hidden == other.trunk_hidden && use_state_features == other.use_state_features &&
         initial_log_std == other.initial_log_std;
}

bool Normalisation::operator==(const Normalisation& other) const {
  return feature_mean == other.feature_mean && feature_std == other.feature_std &&
         value_scale == other.value_scale;
}

bool ModelInfo::operator==(const ModelInfo& other) const {
  return format_version == other.format_version && action_space == other.action_space &&
         action_dim == other.action_dim && action_lower == other.action_lower &&
         action_upper == other.action_upper && image == other.image &&
         state_features == other.state_features && normalisation == other.normalisation &&
         network == other.network && training == other.training &&
         source_revision == other.source_revision;
}

int conv_output_side(int side, int kernel) {
  const int padding = (kernel - 1) / 2;
  return (side + 2 * padding - kernel) / 2 + 1;
}

void validate(const NetworkConfig& config, const ImageSpec& image) {
  if (config.conv_channels.empty())
    throw std::invalid_argument("network: conv_channels must name at least one convolution");
  for (int c : config.conv_channels) {
    if (c < 1 || c > 1024)
      throw std::invalid_argument("network: conv_channels entry " + std::to_string(c) +
                                  " is outside [1, 1024]");
  }
  if (config.conv_kernel < 1 || config.conv_kernel > 9)
    throw std::invalid_argument("network: conv_kernel " + std::to_string(config.conv_kernel) +
                                " is outside [1, 9]");
  for (int h : config.trunk_hidden) {
    if (h < 1 || h > 8192)
      throw std::invalid_argument("network: trunk_hidden entry " + std::to_string(h) +
                                  " is outside [1, 8192]");
  }
  if (config.trunk_hidden.empty())
    throw std::invalid_argument("network: trunk_hidden must name at least one layer");
  int side = image.size_px;
  for (std::size_t i = 0; i < config.conv_channels.size(); ++i) {
    side = conv_output_side(side, config.conv_kernel);
    if (side < 1)
      throw std::invalid_argument("network: " + std::to_string(config.conv_channels.size()) +
                                  " convolutions of kernel " + std::to_string(config.conv_kernel) +
                                  " do not fit a " + std::to_string(image.size_px) + " px image");
  }
  if (!std::isfinite(config.initial_log_std))
    throw std::invalid_argument("network: initial_log_std must be finite");
}

ModelInfo make_model_info(const sim::ActionSpace& space, const ImageSpec& image,
                          const NetworkConfig& network) {
  validate(image);
  validate(network, image);
  const ModelRequirements required = requirements_for(space, image);
  ModelInfo info;
  info.action_space = required.action_space;
  info.action_dim = required.action_dim;
  info.action_lower = required.action_lower;
  info.action_upper = required.action_upper;
  info.image = required.image;
  info.state_features = required.state_features;
  info.network = network;
  info.source_revision = source_revision();
  return info;
}

ModelRequirements requirements_for(const sim::ActionSpace& space, const ImageSpec& image) {
  ModelRequirements r;
  r.action_space = space.kind();
  r.action_dim = space.kind() == sim::ActionSpaceKind::kDiscrete ? space.primitive_count() : 4;
  r.action_lower = space.lower_bound();
  r.action_upper = space.upper_bound();
  r.image = image;
  r.state_features = state_feature_names();
  return r;
}

namespace {

std::string text(double v) {
  return nlohmann::json(v).dump();
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ",") + n;
  return "[" + out + "]";
}

std::vector<std::string> channel_names(const ImageSpec& spec) {
  std::vector<std::string> out;
  for (ImageChannel c : spec.channels) out.emplace_back(to_string(c));
  return out;
}

}  // namespace

std::vector<ModelMismatch> find_mismatches(const ModelInfo& model,
                                           const ModelRequirements& running) {
  std::vector<ModelMismatch> out;
  auto differ = [&](const std::string& key, const std::string& expected, const std::string& found) {
    if (expected != found) out.push_back({key, expected, found});
  };
  differ("action_space", to_string(running.action_space), to_string(model.action_space));
  differ("action_dim", std::to_string(running.action_dim), std::to_string(model.action_dim));
  for (std::size_t i = 0; i < running.action_lower.size(); ++i) {
    differ("action_lower[" + std::to_string(i) + "]", text(running.action_lower[i]),
           text(model.action_lower[i]));
    differ("action_upper[" + std::to_string(i) + "]", text(running.action_upper[i]),
           text(model.action_upper[i]));
  }
  differ("image.size_px", std::to_string(running.image.size_px),
         std::to_string(model.image.size_px));
  differ("image.view_size_m", text(running.image.view_size_m), text(model.image.view_size_m));
  differ("image.frame", to_string(running.image.frame), to_string(model.image.frame));
  differ("image.supersampling", std::to_string(running.image.supersampling),
         std::to_string(model.image.supersampling));
  differ("image.channels", join(channel_names(running.image)), join(channel_names(model.image)));
  differ("state_features", join(running.state_features), join(model.state_features));
  return out;
}

namespace {

std::string mismatch_message(const std::string& file, const std::vector<ModelMismatch>& list) {
  std::string message = "model file '" + file + "' does not match the running configuration: ";
  for (std::size_t i = 0; i < list.size(); ++i) {
    if (i > 0) message += "; ";
    message += list[i].key + ": expected " + list[i].expected + ", found " + list[i].found;
  }
  return message;
}

}  // namespace

ModelMismatchError::ModelMismatchError(const std::string& file,
                                       std::vector<ModelMismatch> mismatches)
    : std::runtime_error(mismatch_message(file, mismatches)), mismatches_(std::move(mismatches)) {}

void check_model_matches(const ModelInfo& model, const ModelRequirements& running,
                         const std::string& file) {
  std::vector<ModelMismatch> list = find_mismatches(model, running);
  if (!list.empty()) throw ModelMismatchError(file, std::move(list));
}

void validate(const ModelInfo& info) {
  validate(info.image);
  validate(info.network, info.image);
  if (info.action_space == sim::ActionSpaceKind::kContinuous && info.action_dim != 4)
    throw std::invalid_argument("model: a continuous policy has action_dim 4, not " +
                                std::to_string(info.action_dim));
  if (info.action_dim < 1 || info.action_dim > 1024)
    throw std::invalid_argument("model: action_dim " + std::to_string(info.action_dim) +
                                " is outside [1, 1024]");
  for (std::size_t i = 0; i < info.action_lower.size(); ++i) {
    if (!(info.action_lower[i] < info.action_upper[i]))
      throw std::invalid_argument("model: action_lower[" + std::to_string(i) +
                                  "] is not below action_upper");
  }
  const std::size_t features = info.state_features.size();
  const Normalisation& n = info.normalisation;
  if (!n.feature_mean.empty() && n.feature_mean.size() != features)
    throw std::invalid_argument("model: normalisation.feature_mean has " +
                                std::to_string(n.feature_mean.size()) + " entries for " +
                                std::to_string(features) + " state features");
  if (!n.feature_std.empty() && n.feature_std.size() != features)
    throw std::invalid_argument("model: normalisation.feature_std has " +
                                std::to_string(n.feature_std.size()) + " entries for " +
                                std::to_string(features) + " state features");
  for (double s : n.feature_std) {
    if (!(s > 0.0)) throw std::invalid_argument("model: normalisation.feature_std must be > 0");
  }
  if (!(n.value_scale > 0.0) || !std::isfinite(n.value_scale))
    throw std::invalid_argument("model: normalisation.value_scale must be positive");
}

void to_json(nlohmann::json& j, const ModelInfo& info) {
  j = nlohmann::json{
      {"format_version", info.format_version},
      {"action_space", to_string(info.action_space)},
      {"action_dim", info.action_dim},
      {"action_lower", info.action_lower},
      {"action_upper", info.action_upper},
      {"image",
       {{"size_px", info.image.size_px},
        {"view_size_m", info.image.view_size_m},
        {"frame", to_string(info.image.frame)},
        {"supersampling", info.image.supersampling},
        {"channels", channel_names(info.image)}}},
      {"state_features", info.state_features},
      {"normalisation",
       {{"feature_mean", info.normalisation.feature_mean},
        {"feature_std", info.normalisation.feature_std},
        {"value_scale", info.normalisation.value_scale}}},
      {"network",
       {{"conv_channels", info.network.conv_channels},
        {"conv_kernel", info.network.conv_kernel},
        {"trunk_hidden", info.network.trunk_hidden},
        {"use_state_features", info.network.use_state_features},
        {"initial_log_std", info.network.initial_log_std}}},
      {"training", info.training},
      {"source_revision", info.source_revision},
  };
}

namespace {

/// Reads j[key] (a path like "image.size_px" for messages) or throws naming it.
template <typename T>
T field(const nlohmann::json& j, const char* key, const std::string& path) {
  const std::string full = path.empty() ? key : path + "." + key;
  if (!j.is_object() || !j.contains(key))
    throw std::invalid_argument("model metadata: missing key '" + full + "'");
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument("model metadata: key '" + full + "' is malformed: " + e.what());
  }
}

}  // namespace

void from_json(const nlohmann::json& j, ModelInfo& info) {
  ModelInfo out;
  out.format_version = field<int>(j, "format_version", "");
  if (out.format_version != ModelInfo::kFormatVersion)
    throw std::invalid_argument("model metadata: format_version " +
                                std::to_string(out.format_version) + " is not the supported " +
                                std::to_string(ModelInfo::kFormatVersion));
  out.action_space = sim::parse_action_space_kind(field<std::string>(j, "action_space", ""));
  out.action_dim = field<int>(j, "action_dim", "");
  out.action_lower = field<sim::ContinuousVector>(j, "action_lower", "");
  out.action_upper = field<sim::ContinuousVector>(j, "action_upper", "");
  const nlohmann::json image = field<nlohmann::json>(j, "image", "");
  out.image.size_px = field<int>(image, "size_px", "image");
  out.image.view_size_m = field<double>(image, "view_size_m", "image");
  out.image.frame = parse_image_frame(field<std::string>(image, "frame", "image"));
  out.image.supersampling = field<int>(image, "supersampling", "image");
  out.image.channels.clear();
  for (const std::string& c : field<std::vector<std::string>>(image, "channels", "image"))
    out.image.channels.push_back(parse_image_channel(c));
  out.state_features = field<std::vector<std::string>>(j, "state_features", "");
  const nlohmann::json norm = field<nlohmann::json>(j, "normalisation", "");
  out.normalisation.feature_mean =
      field<std::vector<double>>(norm, "feature_mean", "normalisation");
  out.normalisation.feature_std = field<std::vector<double>>(norm, "feature_std", "normalisation");
  out.normalisation.value_scale = field<double>(norm, "value_scale", "normalisation");
  const nlohmann::json net = field<nlohmann::json>(j, "network", "");
  out.network.conv_channels = field<std::vector<int>>(net, "conv_channels", "network");
  out.network.conv_kernel = field<int>(net, "conv_kernel", "network");
  out.network.trunk_hidden = field<std::vector<int>>(net, "trunk_hidden", "network");
  out.network.use_state_features = field<bool>(net, "use_state_features", "network");
  out.network.initial_log_std = field<double>(net, "initial_log_std", "network");
  out.training = field<std::map<std::string, std::string>>(j, "training", "");
  out.source_revision = field<std::string>(j, "source_revision", "");
  validate(out);
  info = std::move(out);
}

}  // namespace rhp::heuristic
