#include "rhp/heuristic/learned/network.h"

#include <ATen/core/grad_mode.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "rhp/heuristic/learned/losses.h"
#include "rhp/sim/task_generator.h"

namespace rhp::heuristic {

std::int64_t PolicyDistribution::rows() const {
  return kind == sim::ActionSpaceKind::kContinuous ? mean.size(0) : logits.size(0);
}

torch::Tensor PolicyDistribution::log_prob(const torch::Tensor& actions) const {
  if (kind == sim::ActionSpaceKind::kContinuous)
    return loss::gaussian_log_prob(actions, mean, log_std);
  return loss::categorical_log_prob(logits, actions);
}

torch::Tensor PolicyDistribution::entropy() const {
  if (kind == sim::ActionSpaceKind::kContinuous)
    return loss::gaussian_entropy(log_std).expand({mean.size(0)});
  return loss::categorical_entropy(logits);
}

torch::Tensor kl_divergence(const PolicyDistribution& p, const PolicyDistribution& q) {
  if (p.kind != q.kind) throw std::invalid_argument("kl_divergence: distributions of two kinds");
  if (p.kind == sim::ActionSpaceKind::kContinuous)
    return loss::gaussian_kl(p.mean, p.log_std, q.mean, q.log_std);
  return loss::categorical_kl(p.logits, q.logits);
}

namespace {

/// Fills `t` with U(-bound, bound) draws from `rng`, in the tensor's memory order.
void fill_uniform(torch::Tensor& t, double bound, sim::Rng& rng) {
  const torch::Tensor values = torch::empty(t.sizes(), torch::kFloat32);
  float* p = values.data_ptr<float>();
  for (std::int64_t i = 0; i < values.numel(); ++i)
    p[i] = static_cast<float>(rng.uniform(-bound, bound));
  t.copy_(values);
}

}  // namespace

PolicyValueNetImpl::PolicyValueNetImpl(const ModelInfo& info, std::uint64_t seed)
    : kind_(info.action_space), initial_log_std_(info.network.initial_log_std) {
  validate(info);
  const NetworkConfig& n = info.network;
  feature_count_ = n.use_state_features ? static_cast<int>(info.state_features.size()) : 0;
  int channels = info.image.channel_count();
  int side = info.image.size_px;
  for (std::size_t i = 0; i < n.conv_channels.size(); ++i) {
    convs_.push_back(register_module(
        "conv" + std::to_string(i),
        torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, n.conv_channels[i], n.conv_kernel)
                              .stride(2)
                              .padding((n.conv_kernel - 1) / 2))));
    channels = n.conv_channels[i];
    side = conv_output_side(side, n.conv_kernel);
  }
  // First trunk layer: a Linear over [flattened maps; features], computed as a convolution whose
  // kernel covers the whole last map plus a bias-free Linear over the features (W [x; f] = Wx x
  // + Wf f). libtorch runs that convolution through oneDNN instead of the system BLAS, which on
  // Debian is the reference BLAS: 8x faster at batch 8 here.
  const int first = n.trunk_hidden[0];
  map_fc_ = register_module("fc0_maps",
                            torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, first, side)));
  map_fan_in_ = static_cast<double>(channels * side * side + feature_count_);
  if (feature_count_ > 0) {
    feature_fc_ = register_module(
        "fc0_features",
        torch::nn::Linear(torch::nn::LinearOptions(feature_count_, first).bias(false)));
  }
  int width = first;
  for (std::size_t i = 1; i < n.trunk_hidden.size(); ++i) {
    trunk_.push_back(
        register_module("fc" + std::to_string(i), torch::nn::Linear(width, n.trunk_hidden[i])));
    width = n.trunk_hidden[i];
  }
  policy_head_ = register_module("policy", torch::nn::Linear(width, info.action_dim));
  value_head_ = register_module("value", torch::nn::Linear(width, 1));
  if (kind_ == sim::ActionSpaceKind::kContinuous)
    log_std_ = register_parameter("log_std", torch::zeros({info.action_dim}));
  initialise(seed);
}

void PolicyValueNetImpl::initialise(std::uint64_t seed) {
  at::NoGradGuard no_grad;
  sim::Rng rng(seed);
  auto init = [&](torch::Tensor weight, torch::Tensor bias, double fan_in, double weight_scale,
                  bool zero_bias) {
    const double bound = 1.0 / std::sqrt(fan_in);
    fill_uniform(weight, bound * weight_scale, rng);
    if (zero_bias) {
      bias.zero_();
    } else {
      fill_uniform(bias, bound, rng);
    }
  };
  for (torch::nn::Conv2d& c : convs_) {
    const torch::Tensor& w = c->weight;
    init(c->weight, c->bias, static_cast<double>(w.size(1) * w.size(2) * w.size(3)), 1.0, false);
  }
  // The first trunk layer is one Linear split in two: one fan-in for both parts.
  init(map_fc_->weight, map_fc_->bias, map_fan_in_, 1.0, false);
  if (feature_fc_) fill_uniform(feature_fc_->weight, 1.0 / std::sqrt(map_fan_in_), rng);
  for (torch::nn::Linear& l : trunk_)
    init(l->weight, l->bias, static_cast<double>(l->weight.size(1)), 1.0, false);
  init(policy_head_->weight, policy_head_->bias, static_cast<double>(policy_head_->weight.size(1)),
       0.01, true);
  init(value_head_->weight, value_head_->bias, static_cast<double>(value_head_->weight.size(1)),
       1.0, false);
  if (log_std_.defined()) log_std_.fill_(initial_log_std_);
}

NetworkOutput PolicyValueNetImpl::forward(const torch::Tensor& images,
                                          const torch::Tensor& features) {
  torch::Tensor x = images;
  for (torch::nn::Conv2d& c : convs_) x = c->forward(x).relu_();
  x = map_fc_->forward(x).flatten(1);
  if (feature_fc_) x = x + feature_fc_->forward(features);
  x.relu_();
  for (torch::nn::Linear& l : trunk_) x = l->forward(x).relu_();
  NetworkOutput out;
  out.policy.kind = kind_;
  if (kind_ == sim::ActionSpaceKind::kContinuous) {
    out.policy.mean = policy_head_->forward(x);
    out.policy.log_std = log_std_;
  } else {
    out.policy.logits = policy_head_->forward(x);
  }
  out.value = value_head_->forward(x).squeeze(1);
  return out;
}

Model make_model(const ModelInfo& info, std::uint64_t seed) {
  return Model{info, PolicyValueNet(info, seed)};
}

Model copy_model(const Model& model) {
  Model copy{model.info, PolicyValueNet(model.info, 0)};
  at::NoGradGuard no_grad;
  const auto source = model.net->named_parameters();
  for (auto& item : copy.net->named_parameters()) item.value().copy_(source[item.key()]);
  const auto source_buffers = model.net->named_buffers();
  for (auto& item : copy.net->named_buffers()) item.value().copy_(source_buffers[item.key()]);
  copy.net->train(model.net->is_training());
  return copy;
}

}  // namespace rhp::heuristic
