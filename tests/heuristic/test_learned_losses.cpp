// The loss math against values worked out by hand (float64 tensors; constants to 7 digits).
#include <gtest/gtest.h>

#include <cmath>

#include "rhp/heuristic/learned/losses.h"
#include "tensor_literals.h"

namespace rhp::heuristic::loss {
namespace {

using test_tensors::at;
using test_tensors::d;
using test_tensors::d2;

double scalar(const torch::Tensor& t) {
  return t.item<double>();
}

constexpr double kHalfLog2Pi = 0.9189385;  // ln(2 pi) / 2
constexpr double kLn2 = 0.6931472;
constexpr double kTol = 1e-6;

TEST(GaussianLoss, LogProbabilityOfADiagonalGaussian) {
  // Row 0: a = (1, 0), mean 0, sigma = (1, 2): (-1/2 - 0.9189385) + (0 - ln 2 - 0.9189385).
  // Row 1: a = (0.5, 3), mean (0.5, 1): (0 - 0.9189385) + (-(2/2)^2/2 - ln 2 - 0.9189385).
  const torch::Tensor log_std = d({0.0, std::log(2.0)});
  const torch::Tensor lp =
      gaussian_log_prob(d2({{1.0, 0.0}, {0.5, 3.0}}), d2({{0.0, 0.0}, {0.5, 1.0}}), log_std);
  ASSERT_EQ(lp.sizes(), (torch::IntArrayRef{2}));
  EXPECT_NEAR(at(lp, 0), -0.5 - kHalfLog2Pi - kLn2 - kHalfLog2Pi, kTol);
  EXPECT_NEAR(at(lp, 1), -kHalfLog2Pi - 0.5 - kLn2 - kHalfLog2Pi, kTol);
  EXPECT_NEAR(at(lp, 0), -3.0310242, kTol);
}

TEST(GaussianLoss, EntropyGrowsWithLogStdAndIgnoresTheMean) {
  // (1 + ln 2 pi) / 2 = 1.4189385 per dimension, plus log sigma.
  EXPECT_NEAR(scalar(gaussian_entropy(d({0.0, std::log(2.0)}))), 2 * 1.4189385 + kLn2, kTol);
  EXPECT_NEAR(scalar(gaussian_entropy(d({0.0}))), 1.4189385, kTol);
  const torch::Tensor per_row = gaussian_entropy(d2({{0.0}, {1.0}}));
  EXPECT_NEAR(at(per_row, 1) - at(per_row, 0), 1.0, kTol);
}

TEST(GaussianLoss, ClosedFormKl) {
  // KL(N(0, 1) || N(1, 4)) = ln 2 + (1 + 1) / 8 - 1/2 = 0.4431472; KL(p || p) = 0; the reverse
  // KL(N(1, 4) || N(0, 1)) = -ln 2 + (4 + 1) / 2 - 1/2 = 1.3068528: KL is not symmetric.
  const torch::Tensor kl =
      gaussian_kl(d2({{0.0}, {0.0}}), d({0.0}), d2({{1.0}, {0.0}}), d({std::log(2.0)}));
  EXPECT_NEAR(at(kl, 0), 0.4431472, kTol);
  EXPECT_NEAR(scalar(gaussian_kl(d2({{0.3}}), d({-0.7}), d2({{0.3}}), d({-0.7}))), 0.0, 1e-12);
  EXPECT_NEAR(scalar(gaussian_kl(d2({{1.0}}), d({std::log(2.0)}), d2({{0.0}}), d({0.0}))),
              1.3068528, kTol);
  // Two dimensions add.
  EXPECT_NEAR(scalar(gaussian_kl(d2({{0.0, 0.0}}), d({0.0, 0.0}), d2({{1.0, 1.0}}),
                                 d({std::log(2.0), std::log(2.0)}))),
              2 * 0.4431472, kTol);
}

TEST(CategoricalLoss, LogProbabilityEntropyAndKl) {
  // logits (0, ln 2, ln 3): p = (1/6, 1/3, 1/2).
  const torch::Tensor logits =
      d2({{0.0, std::log(2.0), std::log(3.0)}, {0.0, std::log(2.0), std::log(3.0)}});
  const torch::Tensor actions = torch::tensor(std::vector<int64_t>{2, 0}, torch::kLong);
  const torch::Tensor lp = categorical_log_prob(logits, actions);
  EXPECT_NEAR(at(lp, 0), std::log(0.5), kTol);
  EXPECT_NEAR(at(lp, 1), -std::log(6.0), kTol);
  // H = ln 6 / 6 + ln 3 / 3 + ln 2 / 2 = 0.2986266 + 0.3662041 + 0.3465736.
  EXPECT_NEAR(at(categorical_entropy(logits), 0), 1.0114043, kTol);
  // Adding a constant to the logits changes nothing.
  EXPECT_NEAR(at(categorical_log_prob(logits + 5.0, actions), 0), std::log(0.5), kTol);
  // KL((1/2, 1/2) || (1/4, 3/4)) = ln 2 / 2 + ln(2/3) / 2 = 0.1438410.
  EXPECT_NEAR(scalar(categorical_kl(d2({{0.0, 0.0}}), d2({{0.0, std::log(3.0)}}))), 0.1438410,
              kTol);
  EXPECT_NEAR(scalar(categorical_kl(logits, logits).sum()), 0.0, 1e-12);
}

TEST(PpoLoss, RatioIsClippedOnBothSides) {
  // eps = 0.2; rows (ratio, A): (1.5, +1) -> min(1.5, 1.2) = 1.2; (0.5, +1) -> min(0.5, 0.8) =
  // 0.5; (0.5, -1) -> min(-0.5, -0.8) = -0.8; (1.5, -1) -> min(-1.5, -1.2) = -1.5.
  // Loss = -mean = -(1.2 + 0.5 - 0.8 - 1.5) / 4 = 0.15.
  const torch::Tensor old_lp = d({-1.0, -1.0, -1.0, -1.0});
  const torch::Tensor new_lp =
      (old_lp + d({std::log(1.5), std::log(0.5), std::log(0.5), std::log(1.5)})).requires_grad_();
  const torch::Tensor advantage = d({1.0, 1.0, -1.0, -1.0});
  const torch::Tensor surrogate = ppo_clipped_surrogate(new_lp, old_lp, advantage, 0.2);
  EXPECT_NEAR(scalar(surrogate), 0.15, kTol);
  // Gradient w.r.t. log pi_new: -rho A / 4 where the unclipped term is the minimum, 0 where the
  // clipped one is (the update stops pushing there).
  surrogate.backward();
  const torch::Tensor g = new_lp.grad();
  EXPECT_NEAR(at(g, 0), 0.0, 1e-12) << "ratio above 1 + eps with A > 0: clipped";
  EXPECT_NEAR(at(g, 1), -0.5 / 4.0, kTol) << "ratio below 1 - eps with A > 0: not clipped";
  EXPECT_NEAR(at(g, 2), 0.0, 1e-12) << "ratio below 1 - eps with A < 0: clipped";
  EXPECT_NEAR(at(g, 3), 1.5 / 4.0, kTol) << "ratio above 1 + eps with A < 0: not clipped";
  EXPECT_DOUBLE_EQ(ppo_clip_fraction(new_lp, old_lp, 0.2), 1.0);
  EXPECT_DOUBLE_EQ(ppo_clip_fraction(old_lp, old_lp, 0.2), 0.0);
}

TEST(PpoLoss, InsideTheClipRangeTheSurrogateIsThePlainRatioTimesAdvantage) {
  // ratio 1.1 and 0.9 with eps 0.2: -(1.1 * 2 + 0.9 * (-1)) / 2 = -0.65.
  const torch::Tensor old_lp = d({0.0, 0.0});
  const torch::Tensor new_lp = d({std::log(1.1), std::log(0.9)});
  EXPECT_NEAR(scalar(ppo_clipped_surrogate(new_lp, old_lp, d({2.0, -1.0}), 0.2)), -0.65, kTol);
}

TEST(PpoLoss, EntropyIsABonusThatLowersTheTotal) {
  // No advantage and a perfect value: total = -delta H. With H = 3.5310242 (log_std (0, ln 2))
  // and delta = 0.1: -0.35310242. Raising log_std must lower the total: d total / d log_std =
  // -delta per dimension.
  const torch::Tensor log_std = d({0.0, std::log(2.0)}).requires_grad_();
  const torch::Tensor zero = d({0.0, 0.0});
  PpoCoefficients c;
  c.entropy_bonus = 0.1;
  c.value_weight = 0.5;
  const PpoLoss l = ppo_loss(zero, zero, zero, zero, zero, gaussian_entropy(log_std), c);
  EXPECT_NEAR(scalar(l.entropy), 3.5310242, kTol);
  EXPECT_NEAR(scalar(l.total), -0.35310242, kTol);
  l.total.backward();
  EXPECT_NEAR(at(log_std.grad(), 0), -0.1, kTol);
  EXPECT_NEAR(at(log_std.grad(), 1), -0.1, kTol);
}

TEST(PpoLoss, TotalCombinesSurrogateValueAndEntropy) {
  // surrogate -0.65 (above), value: values (1, 0) against targets (0, 0) -> 0.5, entropy of
  // log_std 0 (one dimension) 1.4189385: total = -0.65 + 0.5 * 0.5 - 0.01 * 1.4189385.
  const torch::Tensor old_lp = d({0.0, 0.0});
  const torch::Tensor new_lp = d({std::log(1.1), std::log(0.9)});
  const PpoLoss l = ppo_loss(new_lp, old_lp, d({2.0, -1.0}), d({1.0, 0.0}), d({0.0, 0.0}),
                             gaussian_entropy(d({0.0})), PpoCoefficients{0.2, 0.5, 0.01});
  EXPECT_NEAR(scalar(l.value), 0.5, kTol);
  EXPECT_NEAR(scalar(l.total), -0.65 + 0.25 - 0.014189385, kTol);
}

TEST(Advantage, OneStepWithTerminalHandling) {
  // gamma 0.9. Row 0: 0.1 + 0.9 * 0.6 - 0.5 = 0.14. Row 1 is terminal: 1.0 - 0.2 = 0.8 (its next
  // value, 0.9, is not used).
  const torch::Tensor r = d({0.1, 1.0});
  const torch::Tensor v = d({0.5, 0.2});
  const torch::Tensor v_next = d({0.6, 0.9});
  const torch::Tensor terminal = d({0.0, 1.0});
  const torch::Tensor a = one_step_advantage(r, v, v_next, terminal, 0.9);
  EXPECT_NEAR(at(a, 0), 0.14, kTol);
  EXPECT_NEAR(at(a, 1), 0.8, kTol);
  const torch::Tensor target = one_step_target(r, v_next, terminal, 0.9);
  EXPECT_NEAR(at(target, 0), 0.64, kTol);
  EXPECT_NEAR(at(target, 1), 1.0, kTol);
  const torch::Tensor bool_terminal = torch::tensor(std::vector<int64_t>{0, 1}).to(torch::kBool);
  EXPECT_NEAR(at(one_step_advantage(r, v, v_next, bool_terminal, 0.9), 1), 0.8, kTol);
}

TEST(Advantage, GaeLambdaOverASegment) {
  // r (0, 0, 1), V (0.2, 0.4, 0.6), V' (0.4, 0.6, -), last terminal; gamma 0.9, lambda 0.5:
  // delta = (0.36 - 0.2, 0.54 - 0.4, 1 - 0.6) = (0.16, 0.14, 0.4);
  // A2 = 0.4, A1 = 0.14 + 0.45 * 0.4 = 0.32, A0 = 0.16 + 0.45 * 0.32 = 0.304.
  const torch::Tensor r = d({0.0, 0.0, 1.0});
  const torch::Tensor v = d({0.2, 0.4, 0.6});
  const torch::Tensor v_next = d({0.4, 0.6, 123.0});
  const torch::Tensor terminal = d({0.0, 0.0, 1.0});
  const torch::Tensor end = d({0.0, 0.0, 1.0});
  const torch::Tensor a = gae_advantage(r, v, v_next, terminal, end, 0.9, 0.5);
  EXPECT_NEAR(at(a, 0), 0.304, kTol);
  EXPECT_NEAR(at(a, 1), 0.32, kTol);
  EXPECT_NEAR(at(a, 2), 0.4, kTol);
  // lambda 0 is the one-step advantage.
  EXPECT_TRUE(torch::allclose(gae_advantage(r, v, v_next, terminal, end, 0.9, 0.0),
                              one_step_advantage(r, v, v_next, terminal, 0.9)));
  // A segment end after row 0 (a truncated roll-out, not terminal) cuts the trace but still
  // bootstraps: A0 = delta0 = 0.16.
  const torch::Tensor cut = gae_advantage(r, v, v_next, terminal, d({1.0, 0.0, 1.0}), 0.9, 0.5);
  EXPECT_NEAR(at(cut, 0), 0.16, kTol);
  EXPECT_NEAR(at(cut, 1), 0.32, kTol);
}

TEST(Advantage, DiscountedReturnsOfDemonstrations) {
  // Two demonstrations: (-0.01, -0.01, 1) and (-0.01, 1); gamma 0.9:
  // G = (-0.01 + 0.9 * 0.89, -0.01 + 0.9, 1, -0.01 + 0.9, 1) = (0.791, 0.89, 1, 0.89, 1).
  const torch::Tensor g =
      discounted_returns(d({-0.01, -0.01, 1.0, -0.01, 1.0}), d({0.0, 0.0, 1.0, 0.0, 1.0}), 0.9);
  EXPECT_NEAR(at(g, 0), 0.791, kTol);
  EXPECT_NEAR(at(g, 1), 0.89, kTol);
  EXPECT_NEAR(at(g, 2), 1.0, kTol);
  EXPECT_NEAR(at(g, 3), 0.89, kTol);
  EXPECT_NEAR(at(g, 4), 1.0, kTol);
}

TEST(ValueLoss, MeanSquaredErrorWithADetachedTarget) {
  // ((1 - 0)^2 + (2 - 0.5)^2) / 2 = 1.625; d/dv = (v - t) = (1, 1.5).
  const torch::Tensor v = d({1.0, 2.0}).requires_grad_();
  const torch::Tensor t = d({0.0, 0.5}).requires_grad_();
  const torch::Tensor l = value_regression(v, t);
  EXPECT_NEAR(scalar(l), 1.625, kTol);
  l.backward();
  EXPECT_NEAR(at(v.grad(), 0), 1.0, kTol);
  EXPECT_NEAR(at(v.grad(), 1), 1.5, kTol);
  EXPECT_FALSE(t.grad().defined()) << "no gradient into the target";
}

TEST(ImitationLoss, NegativeLogLikelihoodPlusAnEntropyPenalty) {
  // nll = -(-1 - 2) / 2 = 1.5; entropy penalty 0.1 * mean(2, 4) = 0.3; value 0.5 * 1.625.
  const torch::Tensor entropy = d({2.0, 4.0}).requires_grad_();
  const ImitationLoss l = imitation_loss(d({-1.0, -2.0}), entropy, d({1.0, 2.0}), d({0.0, 0.5}),
                                         ImitationCoefficients{0.1, 0.5});
  EXPECT_NEAR(scalar(l.nll), 1.5, kTol);
  EXPECT_NEAR(scalar(l.entropy), 3.0, kTol);
  EXPECT_NEAR(scalar(l.total), 1.5 + 0.3 + 0.8125, kTol);
  l.total.backward();
  EXPECT_GT(at(entropy.grad(), 0), 0.0) << "a penalty: more entropy, more loss";
  EXPECT_NEAR(at(entropy.grad(), 0), 0.05, kTol);
}

TEST(ImitationLoss, ValueOnlyRowsTeachTheValueButNotThePolicy) {
  // Row 1 is value-only: nll = 1 (row 0 alone), entropy 2; the value mean is over both rows.
  const torch::Tensor log_prob = d({-1.0, -5.0}).requires_grad_();
  const torch::Tensor entropy = d({2.0, 9.0}).requires_grad_();
  const torch::Tensor value = d({1.0, 2.0}).requires_grad_();
  const ImitationLoss l = imitation_loss(log_prob, entropy, value, d({0.0, 0.5}),
                                         ImitationCoefficients{0.1, 0.5}, d({1.0, 0.0}));
  EXPECT_NEAR(scalar(l.nll), 1.0, kTol);
  EXPECT_NEAR(scalar(l.entropy), 2.0, kTol);
  EXPECT_NEAR(scalar(l.value), 1.625, kTol);
  l.total.backward();
  EXPECT_NEAR(at(log_prob.grad(), 0), -1.0, kTol);
  EXPECT_EQ(at(log_prob.grad(), 1), 0.0) << "a failed episode's action is not imitated";
  EXPECT_EQ(at(entropy.grad(), 1), 0.0);
  // d/dv of 0.5 * mean((v - t)^2) over 2 rows: 0.5 * (v - t).
  EXPECT_NEAR(at(value.grad(), 1), 0.5 * 1.5, kTol) << "its return is learned";
  // Value-only rows weighted 3: (1 * 1^2 + 3 * 1.5^2) / 4 = 1.9375.
  ImitationCoefficients weighted{0.1, 0.5};
  weighted.value_only_weight = 3.0;
  const ImitationLoss w = imitation_loss(d({-1.0, -5.0}), d({2.0, 9.0}), d({1.0, 2.0}),
                                         d({0.0, 0.5}), weighted, d({1.0, 0.0}));
  EXPECT_NEAR(scalar(w.value), 1.9375, kTol);
  EXPECT_NEAR(scalar(w.nll), 1.0, kTol) << "the weight is the value's only";
  // No imitated row at all: the policy terms are 0, not a division by zero.
  const ImitationLoss none = imitation_loss(d({-1.0}), d({2.0}), d({1.0}), d({0.0}),
                                            ImitationCoefficients{0.1, 0.5}, d({0.0}));
  EXPECT_EQ(scalar(none.nll), 0.0);
  EXPECT_NEAR(scalar(none.total), 0.5, kTol);
}

TEST(BaselineLoss, ValueRegressionPlusZetaKl) {
  // value ((1 - 0)^2 + (2 - 0)^2) / 2 = 2.5; kl mean 0.3; zeta 2: 3.1.
  const BaselineLoss l = baseline_update_loss(d({1.0, 2.0}), d({0.0, 0.0}), d({0.2, 0.4}), 2.0);
  EXPECT_NEAR(scalar(l.value), 2.5, kTol);
  EXPECT_NEAR(scalar(l.kl), 0.3, kTol);
  EXPECT_NEAR(scalar(l.total), 3.1, kTol);
}

TEST(BaselineLoss, KlTermPullsTheNewPolicyBackToTheOld) {
  // pi_old = N(0, 1), pi_theta = N(m, 1): KL = m^2 / 2, d/dm = m. At m = 0.4 with zeta 0.5 the
  // gradient on m is 0.5 * 0.4 = 0.2 (towards 0), and at m = 0 it vanishes.
  const torch::Tensor m = d2({{0.4}}).requires_grad_();
  const torch::Tensor kl = gaussian_kl(d2({{0.0}}), d({0.0}), m, d({0.0}));
  const BaselineLoss l = baseline_update_loss(d({0.0}), d({0.0}), kl, 0.5);
  EXPECT_NEAR(scalar(l.kl), 0.08, kTol);
  l.total.backward();
  EXPECT_NEAR(m.grad()[0][0].item<double>(), 0.2, kTol);
}

}  // namespace
}  // namespace rhp::heuristic::loss
