#pragma once
// A learned model's metadata (torch-free): everything needed to use its weights, and the check
// that a model fits the configuration it is about to run in.
//
// The metadata travels in the model file (model_file.h) as JSON. Loading compares it with the
// running configuration (ModelRequirements): action space, action limits, image spec and state
// features must be equal, or the model is refused with every difference named (key, expected,
// found). Network sizes, normalisation, training configuration and source revision describe the
// model and are not compared.

#include <map>
#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhp/heuristic/learned/image.h"
#include "rhp/sim/action.h"

namespace rhp::heuristic {

/// `git describe --always --dirty --tags` of the sources this library was built from, or
/// "unknown" (generated at build time).
const char* source_revision();

/// Sizes of the CNN+DNN (network.h). Each convolution has stride 2, padding (kernel - 1) / 2 and
/// a ReLU; the trunk's fully connected layers take the flattened convolution output and the
/// normalised state features, each followed by a ReLU.
///
/// Defaults are sized for a CPU: 4 x 4 kernels because libtorch 1.13 runs 3 x 3 convolutions of
/// a single image through its native im2col + BLAS path (Debian's default BLAS is the reference
/// implementation) and larger kernels through oneDNN, which measured 3-4x faster at batch 1 here
/// and about as fast at batch 8 (bench_network).
struct NetworkConfig {
  std::vector<int> conv_channels = {16, 32, 32};
  int conv_kernel = 4;
  std::vector<int> trunk_hidden = {128, 64};
  bool use_state_features = true;
  /// Continuous policy: initial log standard deviation, in normalised action units (the action
  /// range maps to [-1, 1]).
  double initial_log_std = -0.7;
  bool operator==(const NetworkConfig& other) const;
};

/// Side of a square map after one of the network's convolutions (stride 2, padding
/// (kernel - 1) / 2): (side + 2 padding - kernel) / 2 + 1, rounded down.
int conv_output_side(int side, int kernel);

/// Throws std::invalid_argument naming the field if the sizes are unusable.
void validate(const NetworkConfig& config, const ImageSpec& image);

/// Input and output scaling. Features enter the network as (f - feature_mean) / feature_std; the
/// value head's output times value_scale is the value in reward units. Continuous actions: the
/// policy's Gaussian lives in normalised units u in which the action limits are [-1, 1]:
/// raw = centre + half_range * u with centre and half range from ModelInfo's action limits.
struct Normalisation {
  std::vector<double> feature_mean;  ///< one per state feature; empty = all 0
  std::vector<double> feature_std;   ///< one per state feature; empty = all 1
  double value_scale = 1.0;
  bool operator==(const Normalisation& other) const;
};

/// Everything a model file holds besides its weights.
struct ModelInfo {
  /// Version of the file layout and of this metadata's meaning; a file of another version is
  /// refused.
  static constexpr int kFormatVersion = 1;

  int format_version = kFormatVersion;
  sim::ActionSpaceKind action_space = sim::ActionSpaceKind::kContinuous;
  /// Policy outputs: 4 (dx, dy, dyaw, jaw) continuous, the primitive count discrete.
  int action_dim = 4;
  /// The action space's lower_bound()/upper_bound() the model was trained with.
  sim::ContinuousVector action_lower{};
  sim::ContinuousVector action_upper{};
  ImageSpec image;
  std::vector<std::string> state_features;  ///< state_feature_names() at training
  Normalisation normalisation;
  NetworkConfig network;
  /// Free-form description of how the model was trained (command, seeds, hyper-parameters).
  std::map<std::string, std::string> training;
  std::string source_revision;

  bool operator==(const ModelInfo& other) const;
};

/// Metadata for a new model of `space` seeing `image`, with this build's features and revision.
ModelInfo make_model_info(const sim::ActionSpace& space, const ImageSpec& image,
                          const NetworkConfig& network = {});

/// What the running configuration requires of a model.
struct ModelRequirements {
  sim::ActionSpaceKind action_space = sim::ActionSpaceKind::kContinuous;
  int action_dim = 4;
  sim::ContinuousVector action_lower{};
  sim::ContinuousVector action_upper{};
  ImageSpec image;
  std::vector<std::string> state_features;
};
ModelRequirements requirements_for(const sim::ActionSpace& space, const ImageSpec& image);

/// One difference between a model and the running configuration, e.g. key "image.size_px",
/// expected "64", found "32".
struct ModelMismatch {
  std::string key;
  std::string expected;
  std::string found;
};
std::vector<ModelMismatch> find_mismatches(const ModelInfo& model,
                                           const ModelRequirements& running);

/// A model that does not fit the running configuration. what(): "model file 'F' does not match
/// the running configuration: key: expected X, found Y; ...".
class ModelMismatchError : public std::runtime_error {
 public:
  ModelMismatchError(const std::string& file, std::vector<ModelMismatch> mismatches);
  [[nodiscard]] const std::vector<ModelMismatch>& mismatches() const { return mismatches_; }

 private:
  std::vector<ModelMismatch> mismatches_;
};

/// A model file that cannot be read: missing, truncated, corrupt, of another format version, or
/// inconsistent. what() names the file and the reason.
class ModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws ModelMismatchError naming `file` if find_mismatches reports anything.
void check_model_matches(const ModelInfo& model, const ModelRequirements& running,
                         const std::string& file);

/// Also checks internal consistency (feature normalisation sizes, action_dim against the space
/// kind, image spec, network sizes); throws std::invalid_argument naming the field.
void validate(const ModelInfo& info);

void to_json(nlohmann::json& j, const ModelInfo& info);
/// Throws std::invalid_argument naming the missing or malformed key.
void from_json(const nlohmann::json& j, ModelInfo& info);

}  // namespace rhp::heuristic
