#pragma once
// (includes libtorch) The heuristic's CNN+DNN: one network with a shared trunk (convolutions over
// the abstract image, then fully connected layers over the flattened maps and the normalised
// state features), a policy head and a value head. Parameter names: conv<i>, fc0_maps and
// fc0_features (the first fully connected layer, see the constructor), fc<i> for the later ones,
// policy, value, log_std (continuous). The paper's reason for sharing: both heads
// need the same low-level features, and learning them together regularises both.
//
// Policy: continuous, a diagonal Gaussian over the normalised action vector u (model_info.h) with
// a learned mean and a state-independent log-std parameter; discrete, a categorical over the
// primitives (logits). Value: one scalar per state, in network units (x value_scale = reward).

#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <vector>

#include "rhp/heuristic/learned/model_info.h"

namespace rhp::heuristic {

/// The policy's action distribution for a batch. Continuous: mean [B, D], log_std [D]; discrete:
/// logits [B, K]. Unused tensors are undefined.
struct PolicyDistribution {
  sim::ActionSpaceKind kind = sim::ActionSpaceKind::kContinuous;
  torch::Tensor mean;
  torch::Tensor log_std;
  torch::Tensor logits;

  [[nodiscard]] std::int64_t rows() const;
  /// log pi(a | s) per row, [B]: actions [B, D] normalised (continuous) or [B] int64 (discrete).
  [[nodiscard]] torch::Tensor log_prob(const torch::Tensor& actions) const;
  /// Entropy per row, [B].
  [[nodiscard]] torch::Tensor entropy() const;
};

/// KL(p || q) per row, [B], closed form; p and q of the same kind and batch.
torch::Tensor kl_divergence(const PolicyDistribution& p, const PolicyDistribution& q);

struct NetworkOutput {
  PolicyDistribution policy;
  torch::Tensor value;  ///< [B], network units
};

class PolicyValueNetImpl : public torch::nn::Module {
 public:
  /// Builds the layers for info's image, state features, action space and network sizes, with
  /// weights from initialise(seed).
  PolicyValueNetImpl(const ModelInfo& info, std::uint64_t seed);

  /// images [B, C, S, S] float, features [B, F] float (normalised; F = 0 or ignored when the
  /// network does not use state features).
  NetworkOutput forward(const torch::Tensor& images, const torch::Tensor& features);

  /// Portable, seeded initialisation (sim::Rng, not torch's global generator): every weight and
  /// bias uniform in +-1/sqrt(fan_in) (libtorch's default bound), the policy head's weights scaled
  /// by 0.01 and its biases zero (an almost uniform / zero-mean first policy), log_std =
  /// initial_log_std.
  void initialise(std::uint64_t seed);

  [[nodiscard]] int feature_count() const { return feature_count_; }

 private:
  sim::ActionSpaceKind kind_;
  int feature_count_ = 0;
  std::vector<torch::nn::Conv2d> convs_;
  torch::nn::Conv2d map_fc_{nullptr};
  torch::nn::Linear feature_fc_{nullptr};
  double map_fan_in_ = 1.0;
  std::vector<torch::nn::Linear> trunk_;
  torch::nn::Linear policy_head_{nullptr};
  torch::nn::Linear value_head_{nullptr};
  torch::Tensor log_std_;
  double initial_log_std_ = 0.0;
};
TORCH_MODULE(PolicyValueNet);

/// A network with its metadata: what a model file holds.
struct Model {
  ModelInfo info;
  PolicyValueNet net{nullptr};
};

/// A new model with freshly initialised weights; validates `info`.
Model make_model(const ModelInfo& info, std::uint64_t seed);
/// An independent deep copy (own parameters), e.g. for another thread or as pi_old.
Model copy_model(const Model& model);

}  // namespace rhp::heuristic
