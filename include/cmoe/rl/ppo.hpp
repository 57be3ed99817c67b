// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// PPO's pieces as rsl_rl v1 (the version legged_gym and the CMoE authors use) computes them:
///
///     ratio     = exp(logp - logp_old)
///     L_surr    = mean( max(-A ratio, -A clip(ratio, 1 - c, 1 + c)) )
///     V_clipped = V_old + clip(V - V_old, -c, c)
///     L_V       = mean( max((V - R)^2, (V_clipped - R)^2) )        (or mean((V - R)^2))
///     lr        <- max(lr_min, lr / 1.5)  if KL > 2 KL*,   min(lr_max, 1.5 lr)  if 0 < KL < KL*/2
///
/// with KL rsl_rl's expression (nn/gaussian.hpp) averaged over the minibatch. Gradients follow
/// autograd's rules exactly: `clamp` passes the gradient on [lo, hi] (inclusive), an element-wise
/// `max` gives it to the larger operand and splits it in half on ties. `PpoConfig` holds every
/// hyper-parameter of the update; `official_ppo_config()` gives the authors' values.

#include "cmoe/contrastive/swav_loss.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/estimators/state_estimator.hpp"
#include "cmoe/estimators/terrain_estimator.hpp"
#include "cmoe/nn/adam.hpp"

#include <algorithm>  // max, min
#include <cmath>      // abs, exp, isfinite
#include <string>     // to_string

namespace cmoe {

/// How the learning rate changes between minibatches.
enum class LrSchedule {
  Fixed,
  Adaptive,  ///< rsl_rl's KL-adaptive rule (the authors' choice)
};

/// Hyper-parameters of PPO and of the CMoE update. Defaults: legged_gym's LeggedRobotCfgPPO as
/// the G1 CMoE config uses it, and the authors' estimator and contrastive settings.
struct PpoConfig {
  Index n_steps = 24;       ///< steps per environment per iteration (num_steps_per_env)
  Index n_epochs = 5;       ///< num_learning_epochs
  Index n_minibatches = 4;  ///< num_mini_batches
  double clip = 0.2;        ///< clip_param (ratio and value clipping)
  double gamma = 0.99;
  double lambda = 0.95;
  double learning_rate = 1e-3;  ///< initial learning rate
  LrSchedule schedule = LrSchedule::Adaptive;
  double desired_kl = 0.01;
  double lr_factor = 1.5;  ///< rsl_rl's adaptation factor
  double lr_min = 1e-5;
  double lr_max = 1e-2;
  double value_coef = 1.0;  ///< value_loss_coef
  double entropy_coef = 0.01;
  /// Imitation (not in the authors' update): the weight of mse(mu, expert action) over the
  /// minibatch, which needs the storage's expert actions. 0: off.
  double imitation_coef = 0.0;
  /// DAgger's aggregation (not in the authors' update; imitation_coef > 0): every update
  /// appends its samples' actor observations and labels to a ring buffer of this many samples
  /// (0: none), and after its PPO steps takes `imitation_replay_steps` Adam steps of
  /// imitation_coef mse(mu, label) alone on minibatches drawn uniformly from the buffer (the
  /// PPO minibatch's size, z_H at its mean, the main step's clipping, an Adam of its own at the
  /// current learning rate). The buffer and that Adam are not part of a checkpoint: a resumed
  /// run starts them afresh.
  Index imitation_replay = 0;
  Index imitation_replay_steps = 0;
  /// Whether the update trains the action std (false: it keeps its value, e.g. a small std
  /// while imitating an expert that exploration noise would topple).
  bool learn_std = true;
  /// Whether the update trains the policy (false: a value warm-up. Each minibatch then takes
  /// one step of value_coef L_V alone on the critics, with an Adam of their own at the current
  /// learning rate, which the KL does not adapt; the actors, the gate, the std, the
  /// estimators and the prototypes keep their values bit for bit. For a policy fitted to
  /// demonstrations whose critic does not know it yet: PPO's first advantages would come from
  /// that critic. The critics' Adam is not part of a checkpoint.)
  bool train_policy = true;
  double max_grad_norm = 1.0;      ///< global norm of the main step
  bool clipped_value_loss = true;  ///< use_clipped_value_loss
  bool normalize_advantages = true;  ///< over the whole batch (rsl_rl v1)
  AdamOptions adam;                ///< the main optimiser (lr is set from learning_rate)

  // estimators (their own Adam at the current learning rate, cmoe_ppo.update_estimators)
  double estimator_max_grad_norm = 10.0;  ///< state_estimator.py / terrain_estimator.py
  double kld_weight = 0.005;              ///< beta of L_CS
  ReparamNoise latent_noise = ReparamNoise::Gaussian;  ///< authors: Uniform (torch.rand_like)
  /// z_H is sampled, not its mean, wherever the authors' module runs in training mode: in the
  /// rollout's and the update's act() and in the contrastive pass.
  bool sample_policy_latent = true;
  AeTarget terrain_target = AeTarget::Input;  ///< authors: its own (noisy) input

  // contrastive (CMoE only)
  double contrastive_coef = 1.0;
  ContrastiveOptions contrastive;
  Index freeze_prototypes_updates = 0;  ///< SwAV freezes them for 313 iterations; CMoE: 0
};

/// The authors' configuration (G1 CMoE, legged_gym defaults).
inline PpoConfig official_ppo_config() { return PpoConfig{}; }

/// Checks every range (counts >= 1, rates and coefficients finite and in their domains).
inline Status validate(const PpoConfig& c) {
  auto bad = [](const char* name, const std::string& range, double v) {
    return make_error(ErrorCode::OutOfRange, name, range, std::to_string(v), "PpoConfig");
  };
  auto finite_nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (c.n_steps < 1 || c.n_steps > (Index(1) << 20)) return bad("n_steps", ">= 1", double(c.n_steps));
  if (c.n_epochs < 1 || c.n_epochs > 100000) return bad("n_epochs", ">= 1", double(c.n_epochs));
  if (c.n_minibatches < 1 || c.n_minibatches > (Index(1) << 20))
    return bad("n_minibatches", ">= 1", double(c.n_minibatches));
  if (!(std::isfinite(c.clip) && c.clip > 0.0)) return bad("clip", "> 0", c.clip);
  if (!(c.gamma >= 0.0 && c.gamma <= 1.0)) return bad("gamma", "in [0, 1]", c.gamma);
  if (!(c.lambda >= 0.0 && c.lambda <= 1.0)) return bad("lambda", "in [0, 1]", c.lambda);
  if (!(std::isfinite(c.lr_min) && c.lr_min > 0.0)) return bad("lr_min", "> 0", c.lr_min);
  if (!(std::isfinite(c.lr_max) && c.lr_max >= c.lr_min)) return bad("lr_max", ">= lr_min", c.lr_max);
  if (!(std::isfinite(c.learning_rate) && c.learning_rate > 0.0))
    return bad("learning_rate", "> 0", c.learning_rate);
  if (!(std::isfinite(c.lr_factor) && c.lr_factor >= 1.0)) return bad("lr_factor", ">= 1", c.lr_factor);
  if (c.schedule == LrSchedule::Adaptive && !(std::isfinite(c.desired_kl) && c.desired_kl > 0.0))
    return bad("desired_kl", "> 0", c.desired_kl);
  if (!finite_nonneg(c.value_coef)) return bad("value_coef", ">= 0", c.value_coef);
  if (!finite_nonneg(c.entropy_coef)) return bad("entropy_coef", ">= 0", c.entropy_coef);
  if (!finite_nonneg(c.imitation_coef)) return bad("imitation_coef", ">= 0", c.imitation_coef);
  if (c.imitation_replay < 0 || c.imitation_replay > (Index(1) << 26))
    return bad("imitation_replay", "in [0, 2^26] samples", double(c.imitation_replay));
  if (c.imitation_replay_steps < 0 || c.imitation_replay_steps > 100000)
    return bad("imitation_replay_steps", "in [0, 100000]", double(c.imitation_replay_steps));
  if (c.imitation_replay_steps > 0 && c.imitation_replay == 0)
    return bad("imitation_replay_steps", "0 without a replay buffer (imitation_replay > 0)",
               double(c.imitation_replay_steps));
  if (!(c.max_grad_norm > 0.0)) return bad("max_grad_norm", "> 0", c.max_grad_norm);
  if (!(c.estimator_max_grad_norm > 0.0))
    return bad("estimator_max_grad_norm", "> 0", c.estimator_max_grad_norm);
  if (!finite_nonneg(c.kld_weight)) return bad("kld_weight", ">= 0", c.kld_weight);
  if (!finite_nonneg(c.contrastive_coef)) return bad("contrastive_coef", ">= 0", c.contrastive_coef);
  if (!(std::isfinite(c.contrastive.temperature) && c.contrastive.temperature > 0.0))
    return bad("contrastive/temperature", "> 0", c.contrastive.temperature);
  if (c.freeze_prototypes_updates < 0)
    return bad("freeze_prototypes_updates", ">= 0", double(c.freeze_prototypes_updates));
  return validate(c.adam);
}

/// rsl_rl's adaptive rule for one minibatch's mean KL; a non-finite KL leaves lr unchanged.
inline double adapt_learning_rate(double lr, double kl_mean, const PpoConfig& c) noexcept {
  if (c.schedule != LrSchedule::Adaptive || !std::isfinite(kl_mean)) return lr;
  if (kl_mean > c.desired_kl * 2.0) return std::max(c.lr_min, lr / c.lr_factor);
  if (kl_mean < c.desired_kl / 2.0 && kl_mean > 0.0) return std::min(c.lr_max, lr * c.lr_factor);
  return lr;
}

/// The clipped surrogate and the fraction of samples whose ratio left [1 - c, 1 + c].
struct SurrogateLoss {
  double loss = 0;
  double clip_fraction = 0;
};

/// L_surr of a minibatch (all 1 x B); writes dL/dlogp (1 x B) when `d_log_prob` is not null.
template <class S>
SurrogateLoss surrogate_loss(const ConstMatrixRef<S>& log_prob, const ConstMatrixRef<S>& old_log_prob,
                             const ConstMatrixRef<S>& advantages, double clip,
                             MatrixRef<S>* d_log_prob = nullptr) noexcept {
  const Index B = log_prob.cols();
  CMOE_ASSERT(old_log_prob.cols() == B && advantages.cols() == B, "surrogate_loss: sizes");
  const S lo = static_cast<S>(1.0 - clip), hi = static_cast<S>(1.0 + clip);
  double sum = 0.0;
  Index clipped = 0;
  for (Index j = 0; j < B; ++j) {
    const S ratio = std::exp(log_prob(0, j) - old_log_prob(0, j));
    const S a = advantages(0, j);
    const bool in_range = ratio >= lo && ratio <= hi;
    const S rc = in_range ? ratio : (ratio < lo ? lo : hi);
    const S s1 = -a * ratio, s2 = -a * rc;
    sum += static_cast<double>(s1 > s2 ? s1 : s2);
    if (!in_range) ++clipped;
    if (d_log_prob != nullptr) {
      // d max(s1, s2)/d ratio: s1 -> -a; s2 -> -a on [lo, hi], 0 outside; ties split
      const S g1 = -a, g2 = in_range ? -a : S(0);
      const S g = s1 > s2 ? g1 : (s1 < s2 ? g2 : S(0.5) * (g1 + g2));
      (*d_log_prob)(0, j) = g * ratio / static_cast<S>(B);
    }
  }
  SurrogateLoss out;
  out.loss = sum / static_cast<double>(B);
  out.clip_fraction = static_cast<double>(clipped) / static_cast<double>(B);
  return out;
}

/// L_V of a minibatch (all 1 x B), clipped around the old values or plain; writes dL/dV.
template <class S>
double value_loss(const ConstMatrixRef<S>& value, const ConstMatrixRef<S>& old_value,
                  const ConstMatrixRef<S>& returns, double clip, bool clipped,
                  MatrixRef<S>* d_value = nullptr) noexcept {
  const Index B = value.cols();
  CMOE_ASSERT(old_value.cols() == B && returns.cols() == B, "value_loss: sizes");
  const S c = static_cast<S>(clip), inv_b = S(1) / static_cast<S>(B);
  double sum = 0.0;
  for (Index j = 0; j < B; ++j) {
    const S v = value(0, j), r = returns(0, j);
    const S e1 = v - r, l1 = e1 * e1;
    if (!clipped) {
      sum += static_cast<double>(l1);
      if (d_value != nullptr) (*d_value)(0, j) = S(2) * e1 * inv_b;
      continue;
    }
    const S dv = v - old_value(0, j);
    const bool in_range = dv >= -c && dv <= c;
    const S vc = old_value(0, j) + (in_range ? dv : (dv < -c ? -c : c));
    const S e2 = vc - r, l2 = e2 * e2;
    sum += static_cast<double>(l1 > l2 ? l1 : l2);
    if (d_value != nullptr) {
      const S g1 = S(2) * e1, g2 = in_range ? S(2) * e2 : S(0);
      const S g = l1 > l2 ? g1 : (l1 < l2 ? g2 : S(0.5) * (g1 + g2));
      (*d_value)(0, j) = g * inv_b;
    }
  }
  return sum / static_cast<double>(B);
}

}  // namespace cmoe
