#include "rhp/heuristic/learned/losses.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace rhp::heuristic::loss {
namespace {

constexpr double kLog2Pi = 1.8378770664093453;  // ln(2 pi)

void require_same_rows(const torch::Tensor& a, const torch::Tensor& b, const char* what) {
  if (a.dim() != 1 || b.dim() != 1 || a.size(0) != b.size(0))
    throw std::invalid_argument(std::string(what) + ": expected two [B] tensors of equal length");
}

std::vector<double> to_doubles(const torch::Tensor& t) {
  const torch::Tensor d = t.detach().to(torch::kCPU, torch::kFloat64).contiguous();
  const double* p = d.data_ptr<double>();
  return {p, p + d.numel()};
}

}  // namespace

torch::Tensor gaussian_log_prob(const torch::Tensor& actions, const torch::Tensor& mean,
                                const torch::Tensor& log_std) {
  const torch::Tensor z = (actions - mean) * torch::exp(-log_std);
  return (-0.5 * z.square() - log_std - 0.5 * kLog2Pi).sum(-1);
}

torch::Tensor gaussian_entropy(const torch::Tensor& log_std) {
  return (log_std + 0.5 * (1.0 + kLog2Pi)).sum(-1);
}

torch::Tensor gaussian_kl(const torch::Tensor& mean_p, const torch::Tensor& log_std_p,
                          const torch::Tensor& mean_q, const torch::Tensor& log_std_q) {
  const torch::Tensor var_p = torch::exp(2.0 * log_std_p);
  const torch::Tensor var_q = torch::exp(2.0 * log_std_q);
  return (log_std_q - log_std_p + (var_p + (mean_p - mean_q).square()) / (2.0 * var_q) - 0.5)
      .sum(-1);
}

torch::Tensor categorical_log_prob(const torch::Tensor& logits, const torch::Tensor& actions) {
  if (logits.dim() != 2 || actions.dim() != 1 || actions.size(0) != logits.size(0))
    throw std::invalid_argument("categorical_log_prob: expected logits [B, K] and actions [B]");
  return torch::log_softmax(logits, -1).gather(1, actions.to(torch::kLong).unsqueeze(1)).squeeze(1);
}

torch::Tensor categorical_entropy(const torch::Tensor& logits) {
  const torch::Tensor log_p = torch::log_softmax(logits, -1);
  return -(log_p.exp() * log_p).sum(-1);
}

torch::Tensor categorical_kl(const torch::Tensor& logits_p, const torch::Tensor& logits_q) {
  const torch::Tensor log_p = torch::log_softmax(logits_p, -1);
  const torch::Tensor log_q = torch::log_softmax(logits_q, -1);
  return (log_p.exp() * (log_p - log_q)).sum(-1);
}

torch::Tensor one_step_target(const torch::Tensor& reward, const torch::Tensor& next_value,
                              const torch::Tensor& terminal, double gamma) {
  const torch::Tensor alive = 1.0 - terminal.to(reward.scalar_type());
  return (reward + gamma * alive * next_value).detach();
}

torch::Tensor one_step_advantage(const torch::Tensor& reward, const torch::Tensor& value,
                                 const torch::Tensor& next_value, const torch::Tensor& terminal,
                                 double gamma) {
  return (one_step_target(reward, next_value, terminal, gamma) - value).detach();
}

torch::Tensor gae_advantage(const torch::Tensor& reward, const torch::Tensor& value,
                            const torch::Tensor& next_value, const torch::Tensor& terminal,
                            const torch::Tensor& segment_end, double gamma, double lambda) {
  require_same_rows(reward, value, "gae_advantage");
  require_same_rows(reward, next_value, "gae_advantage");
  require_same_rows(reward, terminal, "gae_advantage");
  require_same_rows(reward, segment_end, "gae_advantage");
  const std::vector<double> r = to_doubles(reward);
  const std::vector<double> v = to_doubles(value);
  const std::vector<double> v_next = to_doubles(next_value);
  const std::vector<double> done = to_doubles(terminal);
  const std::vector<double> end = to_doubles(segment_end);
  std::vector<double> advantage(r.size());
  double running = 0.0;
  for (std::size_t k = r.size(); k-- > 0;) {
    const bool terminal_k = done[k] != 0.0;
    const bool end_k = end[k] != 0.0 || k + 1 == r.size();
    const double delta = r[k] + (terminal_k ? 0.0 : gamma * v_next[k]) - v[k];
    running = delta + (end_k ? 0.0 : gamma * lambda * running);
    advantage[k] = running;
  }
  return torch::tensor(advantage, torch::kFloat64).to(reward.scalar_type());
}

torch::Tensor discounted_returns(const torch::Tensor& reward, const torch::Tensor& segment_end,
                                 double gamma) {
  require_same_rows(reward, segment_end, "discounted_returns");
  const std::vector<double> r = to_doubles(reward);
  const std::vector<double> end = to_doubles(segment_end);
  std::vector<double> returns(r.size());
  double running = 0.0;
  for (std::size_t k = r.size(); k-- > 0;) {
    const bool end_k = end[k] != 0.0 || k + 1 == r.size();
    running = r[k] + (end_k ? 0.0 : gamma * running);
    returns[k] = running;
  }
  return torch::tensor(returns, torch::kFloat64).to(reward.scalar_type());
}

torch::Tensor value_regression(const torch::Tensor& value, const torch::Tensor& target) {
  return (value - target.detach()).square().mean();
}

torch::Tensor ppo_clipped_surrogate(const torch::Tensor& log_prob_new,
                                    const torch::Tensor& log_prob_old,
                                    const torch::Tensor& advantage, double clip_epsilon) {
  const torch::Tensor ratio = torch::exp(log_prob_new - log_prob_old.detach());
  const torch::Tensor a = advantage.detach();
  const torch::Tensor clipped = torch::clamp(ratio, 1.0 - clip_epsilon, 1.0 + clip_epsilon);
  return -torch::min(ratio * a, clipped * a).mean();
}

double ppo_clip_fraction(const torch::Tensor& log_prob_new, const torch::Tensor& log_prob_old,
                         double clip_epsilon) {
  const torch::Tensor ratio = torch::exp(log_prob_new.detach() - log_prob_old.detach());
  const torch::Tensor outside = (ratio - 1.0).abs() > clip_epsilon;
  return outside.to(torch::kFloat64).mean().item<double>();
}

PpoLoss ppo_loss(const torch::Tensor& log_prob_new, const torch::Tensor& log_prob_old,
                 const torch::Tensor& advantage, const torch::Tensor& value,
                 const torch::Tensor& value_target, const torch::Tensor& entropy,
                 const PpoCoefficients& c) {
  PpoLoss out;
  out.surrogate = ppo_clipped_surrogate(log_prob_new, log_prob_old, advantage, c.clip_epsilon);
  out.value = value_regression(value, value_target);
  out.entropy = entropy.mean();
  out.total = out.surrogate + c.value_weight * out.value - c.entropy_bonus * out.entropy;
  return out;
}

ImitationLoss imitation_loss(const torch::Tensor& log_prob_demo, const torch::Tensor& entropy,
                             const torch::Tensor& value, const torch::Tensor& return_target,
                             const ImitationCoefficients& c, const torch::Tensor& imitate) {
  ImitationLoss out;
  // Every row imitated: plain means (the same floats as without a mask).
  const bool all_imitated = !imitate.defined() || imitate.min().item<double>() > 0.5;
  if (all_imitated) {
    out.nll = -log_prob_demo.mean();
    out.entropy = entropy.mean();
  } else {
    const torch::Tensor mask = imitate.to(log_prob_demo.dtype()).detach();
    const torch::Tensor rows = mask.sum().clamp_min(1.0);
    out.nll = -(log_prob_demo * mask).sum() / rows;
    out.entropy = (entropy * mask).sum() / rows;
  }
  if (all_imitated || c.value_only_weight == 1.0) {
    out.value = value_regression(value, return_target);
  } else {
    const torch::Tensor mask = imitate.to(value.dtype()).detach();
    const torch::Tensor w = mask + (1.0 - mask) * c.value_only_weight;
    out.value = (w * (value - return_target.detach()).square()).sum() / w.sum().clamp_min(1e-12);
  }
  out.total = out.nll + c.entropy_penalty * out.entropy + c.value_weight * out.value;
  return out;
}

BaselineLoss baseline_update_loss(const torch::Tensor& value, const torch::Tensor& value_target,
                                  const torch::Tensor& kl, double zeta) {
  BaselineLoss out;
  out.value = value_regression(value, value_target);
  out.kl = kl.mean();
  out.total = out.value + zeta * out.kl;
  return out;
}

}  // namespace rhp::heuristic::loss
