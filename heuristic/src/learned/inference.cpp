#include "rhp/heuristic/learned/inference.h"

#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>

#include <cmath>
#include <stdexcept>

namespace rhp::heuristic {
namespace {

constexpr double kLog2Pi = 1.8378770664093453;  // ln(2 pi)

bool has_capacity(const torch::Tensor& t, std::int64_t rows) {
  return t.defined() && t.size(0) >= rows;
}

}  // namespace

void encode_states(const std::vector<const sim::SceneState*>& states, const ModelInfo& info,
                   EncodedBatch& out) {
  const auto rows = static_cast<std::int64_t>(states.size());
  const int size = info.image.size_px;
  const int features = info.network.use_state_features ? state_feature_count() : 0;
  const int channels = info.image.channel_count();
  if (!has_capacity(out.image_storage, rows) || out.image_storage.size(1) != channels ||
      out.image_storage.size(2) != size)
    out.image_storage = torch::empty({rows, channels, size, size}, torch::kFloat32);
  if (!has_capacity(out.feature_storage, rows) || out.feature_storage.size(1) != features)
    out.feature_storage = torch::empty({rows, features}, torch::kFloat32);
  out.images = out.image_storage.narrow(0, 0, rows);
  out.features = out.feature_storage.narrow(0, 0, rows);
  float* images = out.images.data_ptr<float>();
  float* feature_rows = out.features.data_ptr<float>();
  const auto image_stride = static_cast<std::size_t>(info.image.element_count());
  const Normalisation& n = info.normalisation;
  for (std::size_t i = 0; i < states.size(); ++i) {
    render_image(*states[i], info.image, images + i * image_stride);
    if (features == 0) continue;
    float* f = feature_rows + i * static_cast<std::size_t>(features);
    state_features(*states[i], info.image, f);
    for (std::size_t k = 0; k < static_cast<std::size_t>(features); ++k) {
      const double mean = n.feature_mean.empty() ? 0.0 : n.feature_mean[k];
      const double std = n.feature_std.empty() ? 1.0 : n.feature_std[k];
      f[k] = static_cast<float>((static_cast<double>(f[k]) - mean) / std);
    }
  }
}

EncodedBatch encode_states(const std::vector<const sim::SceneState*>& states,
                           const ModelInfo& info) {
  EncodedBatch out;
  encode_states(states, info, out);
  return out;
}

InferenceEngine::InferenceEngine(const Model& model, ForwardMode mode)
    : model_(copy_model(model)), mode_(mode) {
  model_.net->eval();
}

InferenceEngine::~InferenceEngine() = default;

std::unique_ptr<InferenceEngine> InferenceEngine::clone() const {
  return std::make_unique<InferenceEngine>(model_, mode_);
}

const InferenceResult& InferenceEngine::run(const std::vector<const sim::SceneState*>& states) {
  c10::InferenceMode inference;
  const auto rows = static_cast<std::int64_t>(states.size());
  const bool continuous = model_.info.action_space == sim::ActionSpaceKind::kContinuous;
  const double value_scale = model_.info.normalisation.value_scale;
  result_.rows = static_cast<int>(rows);
  result_.intra_op_threads = at::get_num_threads();
  if (mode_ == ForwardMode::kBatched || rows == 0) {
    encode_states(states, model_.info, batch_);
    const NetworkOutput o = model_.net->forward(batch_.images, batch_.features);
    if (continuous) {
      result_.mean = o.policy.mean.contiguous();
      result_.log_std = o.policy.log_std.detach().contiguous();
    } else {
      result_.logits = o.policy.logits.contiguous();
    }
    result_.value =
        value_scale == 1.0 ? o.value.contiguous() : (o.value * value_scale).contiguous();
    return result_;
  }
  // One forward per state through the same batch-1 buffers: a row's bits cannot depend on the
  // batch it came in.
  const int dim = model_.info.action_dim;
  torch::Tensor policy = torch::empty({rows, dim}, torch::kFloat32);
  torch::Tensor value = torch::empty({rows}, torch::kFloat32);
  std::vector<const sim::SceneState*> one(1);
  for (std::int64_t i = 0; i < rows; ++i) {
    one[0] = states[static_cast<std::size_t>(i)];
    encode_states(one, model_.info, single_);
    const NetworkOutput o = model_.net->forward(single_.images, single_.features);
    policy[i].copy_(continuous ? o.policy.mean[0] : o.policy.logits[0]);
    value[i].copy_(value_scale == 1.0 ? o.value[0] : o.value[0] * value_scale);
    if (continuous && i == 0) result_.log_std = o.policy.log_std.detach().contiguous();
  }
  if (continuous) {
    result_.mean = policy;
  } else {
    result_.logits = policy;
  }
  result_.value = value;
  return result_;
}

sim::PolicySample sample_policy(const InferenceResult& result, int row, const ModelInfo& info,
                                const sim::ActionSpace& space, sim::Rng& rng, bool greedy,
                                double temperature) {
  if (!(temperature > 0.0) || !std::isfinite(temperature))
    throw std::invalid_argument("sample_policy: temperature must be a positive number");
  const double log_t = std::log(temperature);
  if (row < 0 || row >= result.rows)
    throw std::out_of_range("sample_policy: row " + std::to_string(row) + " of " +
                            std::to_string(result.rows));
  sim::PolicySample out;
  const auto r = static_cast<std::size_t>(row);
  if (info.action_space == sim::ActionSpaceKind::kContinuous) {
    const float* mean = result.mean.data_ptr<float>() + r * 4;
    const float* log_std = result.log_std.data_ptr<float>();
    for (std::size_t d = 0; d < 4; ++d) {
      const double centre = 0.5 * (info.action_lower[d] + info.action_upper[d]);
      const double half = 0.5 * (info.action_upper[d] - info.action_lower[d]);
      const double ls = static_cast<double>(log_std[d]) + log_t;
      const double z = greedy ? 0.0 : rng.normal();
      const double u = static_cast<double>(mean[d]) + std::exp(ls) * z;
      out.raw[d] = centre + half * u;
      // Density of raw = centre + half u: the normalised density over the Jacobian half.
      out.log_prob += -0.5 * z * z - ls - 0.5 * kLog2Pi - std::log(half);
    }
    out.action = space.from_vector(out.raw, nullptr);
    return out;
  }
  const auto k = static_cast<std::size_t>(info.action_dim);
  const float* logits = result.logits.data_ptr<float>() + r * k;
  auto logit = [&](std::size_t i) { return static_cast<double>(logits[i]) / temperature; };
  double max_logit = logit(0);
  std::size_t best = 0;
  for (std::size_t i = 1; i < k; ++i) {
    if (logit(i) > max_logit) {
      max_logit = logit(i);
      best = i;
    }
  }
  double total = 0.0;
  for (std::size_t i = 0; i < k; ++i) total += std::exp(logit(i) - max_logit);
  const double log_norm = max_logit + std::log(total);
  std::size_t chosen = best;
  if (!greedy) {
    const double u = rng.uniform() * total;
    double cumulative = 0.0;
    chosen = k - 1;
    for (std::size_t i = 0; i < k; ++i) {
      cumulative += std::exp(logit(i) - max_logit);
      if (u < cumulative) {
        chosen = i;
        break;
      }
    }
  }
  out.primitive = static_cast<int>(chosen);
  out.log_prob = logit(chosen) - log_norm;
  out.action = space.primitive(out.primitive);
  return out;
}

}  // namespace rhp::heuristic
