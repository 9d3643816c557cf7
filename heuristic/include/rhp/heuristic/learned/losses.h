#pragma once
// (includes libtorch) The loss math of imitation learning, PPO and the baseline update, as free
// functions on tensors (CPU, float or double). Shapes: B rows (transitions), D action dimensions,
// K primitives. Continuous actions are in the policy's normalised units (model_info.h).
//
// Gradient contract: targets, advantages and old log-probabilities are detached inside the
// functions that take them, so a loss's gradient flows only into the current network's outputs
// (log_prob_new, value, entropy, the new distribution of a KL). The old distribution handed to a
// KL must come from a no-grad forward or be detached by the caller.

#include <torch/types.h>

namespace rhp::heuristic::loss {

// ---- Distributions ----------------------------------------------------------------------------

/// Diagonal Gaussian: sum over the last dimension of log N(a | mean, exp(log_std)^2).
/// actions, mean: [B, D]; log_std: [D] (state-independent, broadcast) or [B, D]. Returns [B].
torch::Tensor gaussian_log_prob(const torch::Tensor& actions, const torch::Tensor& mean,
                                const torch::Tensor& log_std);
/// Entropy of the diagonal Gaussian: sum of (log_std + (1 + ln 2 pi) / 2) over the last dimension.
/// [D] -> scalar, [B, D] -> [B]. Independent of the mean.
torch::Tensor gaussian_entropy(const torch::Tensor& log_std);
/// Closed-form KL(p || q) of diagonal Gaussians, summed over the last dimension:
/// log(sq / sp) + (sp^2 + (mp - mq)^2) / (2 sq^2) - 1/2. Returns [B].
torch::Tensor gaussian_kl(const torch::Tensor& mean_p, const torch::Tensor& log_std_p,
                          const torch::Tensor& mean_q, const torch::Tensor& log_std_q);

/// Categorical over K primitives given unnormalised logits [B, K]; actions [B] (int64 indices).
/// Returns log softmax(logits)[b, actions[b]], [B].
torch::Tensor categorical_log_prob(const torch::Tensor& logits, const torch::Tensor& actions);
/// -sum_k p_k log p_k, [B].
torch::Tensor categorical_entropy(const torch::Tensor& logits);
/// KL(p || q) = sum_k p_k (log p_k - log q_k), [B].
torch::Tensor categorical_kl(const torch::Tensor& logits_p, const torch::Tensor& logits_q);

// ---- Advantages and returns -----------------------------------------------------------------
// reward, value, next_value: [B]; terminal, segment_end: [B], 1 where true, 0 otherwise (any
// dtype). A terminal transition (success, drop) has no value beyond it; a segment end (the last
// transition of an episode or of a truncated roll-out in the batch) stops the GAE trace but, if
// not terminal, still bootstraps from next_value.

/// r + gamma (1 - terminal) next_value: the value target of the paper's Eq. 1 and 2. Detached.
torch::Tensor one_step_target(const torch::Tensor& reward, const torch::Tensor& next_value,
                              const torch::Tensor& terminal, double gamma);
/// The paper's advantage r + gamma (1 - terminal) v_old(s') - v_old(s). Detached.
torch::Tensor one_step_advantage(const torch::Tensor& reward, const torch::Tensor& value,
                                 const torch::Tensor& next_value, const torch::Tensor& terminal,
                                 double gamma);
/// GAE(lambda) over transitions in time order (segments laid end to end):
/// delta_t = r_t + gamma (1 - terminal_t) V(s'_t) - V(s_t),
/// A_t = delta_t + gamma lambda (1 - segment_end_t) A_{t+1}; the last row is always a segment end.
/// lambda = 0 is the one-step advantage. Detached, [B], float64 arithmetic, input dtype out.
torch::Tensor gae_advantage(const torch::Tensor& reward, const torch::Tensor& value,
                            const torch::Tensor& next_value, const torch::Tensor& terminal,
                            const torch::Tensor& segment_end, double gamma, double lambda);
/// Discounted return of each transition to its segment's end: G_t = r_t + gamma (1 -
/// segment_end_t) G_{t+1}; the last row is always a segment end. The imitation value target of
/// demonstrations (which end at the goal). Detached, [B].
torch::Tensor discounted_returns(const torch::Tensor& reward, const torch::Tensor& segment_end,
                                 double gamma);

// ---- Losses (scalars, to be minimised) ------------------------------------------------------

/// mean[(value - target)^2]; target detached.
torch::Tensor value_regression(const torch::Tensor& value, const torch::Tensor& target);

/// PPO's clipped surrogate: mean[-min(rho A, clip(rho, 1 - eps, 1 + eps) A)] with
/// rho = exp(log_prob_new - log_prob_old). log_prob_old and advantage detached.
torch::Tensor ppo_clipped_surrogate(const torch::Tensor& log_prob_new,
                                    const torch::Tensor& log_prob_old,
                                    const torch::Tensor& advantage, double clip_epsilon);
/// Share of rows whose ratio lies outside [1 - eps, 1 + eps] (a diagnostic, no gradient).
double ppo_clip_fraction(const torch::Tensor& log_prob_new, const torch::Tensor& log_prob_old,
                         double clip_epsilon);

struct PpoCoefficients {
  double clip_epsilon = 0.2;    ///< epsilon
  double value_weight = 0.5;    ///< beta
  double entropy_bonus = 0.01;  ///< delta >= 0: higher entropy lowers the loss
};

struct PpoLoss {
  torch::Tensor total;      ///< surrogate + beta value - delta entropy
  torch::Tensor surrogate;  ///< ppo_clipped_surrogate
  torch::Tensor value;      ///< value_regression to the one-step target
  torch::Tensor entropy;    ///< mean entropy of the current policy (a bonus: subtracted)
};
/// The paper's Eq. 1. The paper writes "+ delta H" for an entropy bonus "added to encourage
/// exploration"; in a loss that is minimised a bonus is subtracted, so total = surrogate +
/// beta value - delta mean(entropy). entropy: [B] or a scalar (state-independent log-std).
PpoLoss ppo_loss(const torch::Tensor& log_prob_new, const torch::Tensor& log_prob_old,
                 const torch::Tensor& advantage, const torch::Tensor& value,
                 const torch::Tensor& value_target, const torch::Tensor& entropy,
                 const PpoCoefficients& coefficients);

struct ImitationCoefficients {
  double entropy_penalty = 0.01;  ///< eta >= 0: higher entropy raises the loss
  double value_weight = 0.5;
  /// Weight of a value-only row in the value term (imitated rows weigh 1): the value term is
  /// then sum w (v - G)^2 / sum w.
  double value_only_weight = 1.0;
};
struct ImitationLoss {
  torch::Tensor total;  ///< nll + eta entropy + value_weight value
  torch::Tensor nll;    ///< -mean log pi(a_demo | s)
  torch::Tensor entropy;
  torch::Tensor value;  ///< value_regression to the demonstrations' discounted returns
};
/// Imitation learning: the policy fits the demonstrated actions with a penalty on high-entropy
/// distributions, the value head the discounted return of the demonstrations.
/// `imitate` (optional, float 0/1 per row): rows with 0 are value-only — states of a teacher's
/// failed episodes, whose returns the value must learn but whose actions the policy must not —
/// and nll and entropy are means over the rows with 1 (0 if there are none); the value term is
/// a mean over all rows, value-only ones weighted by coefficients.value_only_weight. Undefined:
/// every row is imitated.
ImitationLoss imitation_loss(const torch::Tensor& log_prob_demo, const torch::Tensor& entropy,
                             const torch::Tensor& value, const torch::Tensor& return_target,
                             const ImitationCoefficients& coefficients,
                             const torch::Tensor& imitate = {});

struct BaselineLoss {
  torch::Tensor total;  ///< value + zeta kl
  torch::Tensor value;  ///< value_regression to the collecting policy's one-step targets
  torch::Tensor kl;     ///< mean KL(pi_old || pi_theta)
};
/// The paper's Eq. 2, the baseline update before each optimisation over a batch: the value head
/// learns the value of the policy that collected the batch while zeta KL(pi_old || pi_theta), kl
/// [B], keeps that policy where it was.
BaselineLoss baseline_update_loss(const torch::Tensor& value, const torch::Tensor& value_target,
                                  const torch::Tensor& kl, double zeta);

}  // namespace rhp::heuristic::loss
