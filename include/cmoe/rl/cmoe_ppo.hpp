// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The CMoE PPO update (the authors' CMoEPPO.update), for CMoE, Vanilla MoE and Base. For every
/// epoch and minibatch, in this order:
///
///   1. act() on the minibatch's actor observations with the current networks (z_H sampled
///      when `sample_policy_latent`), log-probabilities of the stored actions, entropy, values
///      (mixed with the detached gate weights of that act());
///   2. the mean KL to the acting policy adapts the learning rate (rsl_rl's rule);
///   3. each estimator takes one step on its own loss with its own Adam at the new learning
///      rate, gradients clipped to norm 10: L_CS with targets critic[v] and next_critic[3:48],
///      L_AE with its own input (or the critic's noise-free heights);
///   4. CMoE: the contrastive loss, with the policy input rebuilt from the updated estimators and
///      a second gate pass (compute_contrastive_loss), prototypes normalised first;
///   5. total = L_surr + value_coef L_V + contrastive_coef L_C - entropy_coef H
///      (+ imitation_coef mse(mu, expert action) when imitating); one backward,
///      global-norm clipping to max_grad_norm and an Adam step of every parameter but the
///      estimators' (their gradients from this loss are zero: their outputs are constants).
///
/// The permutation of the samples is drawn once per update and reused by every epoch (rsl_rl
/// v1); minibatch k holds the samples perm[k m, (k + 1) m) with m = T N / n_minibatches. The
/// randomness (permutation and reparameterisation noise) comes from an `Rng`, or from the
/// caller, to replay a reference run exactly.
///
/// A minibatch whose loss or gradient is not finite takes no main step (counted in
/// `n_skipped`, reported in `status`) instead of spreading NaN into the parameters.
///
/// With `train_policy` false (a value warm-up, PpoConfig) every minibatch takes step 1 and then
/// one step of value_coef L_V alone on the critics, with their own Adam at the learning rate
/// as it stands: no KL adaptation, no estimator or contrastive step, nothing else moves.
///
/// With `imitation_replay` (DAgger's aggregated data set, PpoConfig), after the epochs the
/// update appends its samples' actor observations and labels to the trainer's ring buffer and
/// takes `imitation_replay_steps` more steps of imitation_coef mse(mu, label) alone
/// (imitation_loss_gradient()) on minibatches drawn uniformly from it, with an Adam of their
/// own; their indices come from the update's Rng (or, with the caller's permutation and noise,
/// from the trainer's own, seeded once). Without it the update is the one above, bit for bit.

#include "cmoe/contrastive/swav_loss.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/adam.hpp"
#include "cmoe/nn/gaussian.hpp"
#include "cmoe/nn/grad_clip.hpp"
#include "cmoe/nn/mse.hpp"
#include "cmoe/nn/parameters.hpp"
#include "cmoe/policy/actor_critic.hpp"
#include "cmoe/rl/env.hpp"
#include "cmoe/rl/ppo.hpp"
#include "cmoe/rl/rollout_storage.hpp"

#include <algorithm>   // min
#include <cmath>       // isfinite
#include <cstdint>     // int64_t
#include <functional>  // function
#include <string>      // string, to_string
#include <vector>      // vector

namespace cmoe {

/// Statistics of one update: means over its minibatch steps, and the final learning rate.
struct PpoUpdateStats {
  double surrogate_loss = 0;
  double value_loss = 0;
  double entropy = 0;           ///< mean per-sample entropy
  double contrastive_loss = 0;  ///< CMoE
  double total_loss = 0;
  double state_estimator_loss = 0;  ///< L_CS
  double velocity_loss = 0;
  double reconstruction_loss = 0;
  double kld = 0;
  double terrain_estimator_loss = 0;  ///< L_AE (not Vanilla MoE)
  double imitation_loss = 0;          ///< mse(mu, expert action) (imitation_coef > 0)
  double replay_loss = 0;             ///< mse(mu, label) of the replay steps, before each step
  Index replay_samples = 0;           ///< samples in the replay buffer after the update
  Index replay_steps = 0;             ///< replay steps taken
  double kl_mean = 0;                 ///< mean KL(acting policy || current) before each step
  double clip_fraction = 0;
  double grad_norm = 0;               ///< global norm of the main gradient before clipping
  double learning_rate = 0;           ///< after the update
  std::vector<double> gate_weight_mean;  ///< mean gate weight per expert over the update
  Index n_steps = 0;                     ///< minibatch steps taken
  Index n_skipped = 0;                   ///< minibatch steps skipped (non-finite loss/gradient)
  Status status;                         ///< the first problem met, if any
};

/// Which reparameterisation noise a draw is for.
enum class LatentDraw {
  Policy,          ///< act() of the update (n_latent x m)
  StateEstimator,  ///< L_CS
  Contrastive,     ///< the contrastive pass's policy input (CMoE)
};

/// Fills eps (n_latent x m) for a draw of epoch `epoch`, minibatch `k`.
template <class S>
using LatentNoiseSource = std::function<void(LatentDraw, Index epoch, Index k, MatrixRef<S> eps)>;

namespace detail {
inline bool is_estimator_tensor(const std::string& name) {
  auto starts = [&name](const char* p) { return name.rfind(p, 0) == 0; };
  return starts("state_estimator.") || starts("terrain_estimator.");
}
// experts.{i}.std: each expert's std exists in the authors' module but is never used
inline bool is_dead_tensor(const std::string& name) {
  const std::string suffix = ".std";
  return name.rfind("experts.", 0) == 0 && name.size() > suffix.size() &&
         name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}
template <class T>
TensorList<T> policy_tensors(const TensorList<T>& all) {
  TensorList<T> out;
  for (const auto& t : all)
    if (!is_estimator_tensor(t.name) && !is_dead_tensor(t.name)) out.push_back(t);
  return out;
}
/// The critics' parameters (Base's `critic.*`, the experts' `experts.i.critic.*`).
template <class T>
TensorList<T> critic_tensors(const TensorList<T>& all) {
  TensorList<T> out;
  for (const auto& t : all)
    if (t.name.rfind("critic.", 0) == 0 || t.name.find(".critic.") != std::string::npos) out.push_back(t);
  return out;
}
template <class S>
void gather_columns(const Matrix<S>& src, const Index* idx, Index n, Matrix<S>& dst) noexcept {
  for (Index j = 0; j < n; ++j) dst.col(j) = src.col(idx[j]);
}
}  // namespace detail

/// The imitation loss of DAgger's replay, coef mse(mu, labels) of the action mean at `obs`
/// (n_actor_obs x B; z_H at its mean), returned; its gradient with respect to the actor and
/// the gate is added into `grad` (the estimators' outputs are constants, the critic and the
/// std get nothing). `ws` is a training workspace of batch B, `d_mu` (n_actions x B) scratch.
template <class S>
double imitation_loss_gradient(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
                               const ConstMatrixRef<S>& obs, const ConstMatrixRef<S>& labels,
                               double coef, ActorCriticGrad<S>& grad, Matrix<S>& d_mu) {
  act(m, ws, obs);
  const auto mu = action_mean(ws);
  const double loss = coef * mse<S>(mu, labels);
  d_mu.resize(mu.rows(), mu.cols());
  mse_backward<S>(mu, labels, d_mu, static_cast<S>(coef));
  actor_backward(m, ws, d_mu, grad);
  return loss;
}

/// The trainer's state (learning rate, the three Adam optimisers) and its buffers, sized for one
/// model and one batch size. The model is passed to every call and must keep its layout.
template <class S>
class CmoePpo {
 public:
  CmoePpo() = default;

  /// For `model` (its current parameters only size the optimisers) and rollouts of
  /// `batch_size` = T N samples. The config must validate; see `make_cmoe_ppo` for a checked
  /// construction.
  CmoePpo(const ActorCritic<S>& model, const PpoConfig& config, Index batch_size)
      : config_(config), lr_(config.learning_rate) {
    CMOE_ASSERT(validate(config).ok(), "CmoePpo: invalid PpoConfig");
    CMOE_ASSERT(batch_size >= config.n_minibatches, "CmoePpo: batch smaller than n_minibatches");
    batch_ = batch_size;
    mb_ = batch_size / config.n_minibatches;
    ActorCritic<S>& m = const_cast<ActorCritic<S>&>(model);  // views only size the optimisers
    AdamOptions main = config.adam, est = config.adam;
    main.lr = est.lr = lr_;
    grad_ = ActorCriticGrad<S>(model);
    adam_ = Adam<S>(detail::policy_tensors(tensors(m)), main);
    critic_adam_ = Adam<S>(detail::critic_tensors(tensors(m)), main);
    se_grad_ = StateEstimatorGrad<S>(model.state_estimator);
    se_adam_ = Adam<S>(tensors(m.state_estimator), est);
    if (model.config.has_terrain_estimator()) {
      te_grad_ = TerrainEstimatorGrad<S>(model.terrain_estimator);
      te_adam_ = Adam<S>(tensors(m.terrain_estimator), est);
    }
    ws_ = make_workspace(model, mb_, WorkspaceKind::Training);
    const ObservationLayout L = model.layout();
    const Index n_act = model.n_actions(), nz = model.state_estimator.n_latent();
    obs_ = Matrix<S>::Zero(L.actor_size, mb_);
    critic_ = Matrix<S>::Zero(L.critic_size, mb_);
    next_critic_ = Matrix<S>::Zero(L.critic_size, mb_);
    actions_ = old_mu_ = old_sigma_ = d_mu_ = expert_ = d_imitation_ = Matrix<S>::Zero(n_act, mb_);
    old_logp_ = old_value_ = returns_ = adv_ = d_logp_ = d_value_ = Matrix<S>::Zero(1, mb_);
    logp_ = entropy_ = kl_ = d_entropy_ = Vector<S>::Zero(mb_);
    d_sigma_ = d_sigma_entropy_ = Vector<S>::Zero(n_act);
    eps_policy_ = eps_state_ = eps_contrastive_ = Matrix<S>::Zero(nz, mb_);
    perm_.resize(static_cast<std::size_t>(mb_ * config.n_minibatches));
    if (config.imitation_replay > 0) {
      replay_obs_ = Matrix<S>::Zero(L.actor_size, config.imitation_replay);
      replay_labels_ = Matrix<S>::Zero(n_act, config.imitation_replay);
      replay_adam_ = Adam<S>(detail::policy_tensors(tensors(m)), main);
    }
  }

  const PpoConfig& config() const noexcept { return config_; }
  double learning_rate() const noexcept { return lr_; }
  void set_learning_rate(double lr) noexcept { lr_ = lr; }
  /// The imitation weight from the next update on (an annealing schedule; >= 0, finite).
  void set_imitation_coef(double c) noexcept {
    if (std::isfinite(c) && c >= 0) config_.imitation_coef = c;
  }
  /// Whether the next updates train the policy or the critics alone (PpoConfig::train_policy).
  void set_train_policy(bool on) noexcept { config_.train_policy = on; }
  Index batch_size() const noexcept { return batch_; }
  Index minibatch_size() const noexcept { return mb_; }
  std::int64_t updates() const noexcept { return updates_; }  ///< updates done
  /// Sets the update counter (when restoring a checkpoint: it gates the prototypes' freeze).
  void set_updates(std::int64_t n) noexcept { updates_ = n; }
  Adam<S>& optimizer() noexcept { return adam_; }
  /// The critics' own optimiser, which steps where the policy is not trained (train_policy).
  const Adam<S>& critic_optimizer() const noexcept { return critic_adam_; }
  /// The replay buffer (imitation_replay > 0): its samples, oldest first once it has wrapped
  /// round (column i of the observations goes with column i of the labels).
  Index replay_size() const noexcept { return replay_count_; }
  Matrix<S> replay_observations() const { return replay_ordered(replay_obs_); }
  Matrix<S> replay_labels() const { return replay_ordered(replay_labels_); }
  const Adam<S>& replay_optimizer() const noexcept { return replay_adam_; }
  Adam<S>& state_estimator_optimizer() noexcept { return se_adam_; }
  Adam<S>& terrain_estimator_optimizer() noexcept { return te_adam_; }
  const Adam<S>& optimizer() const noexcept { return adam_; }
  const Adam<S>& state_estimator_optimizer() const noexcept { return se_adam_; }
  const Adam<S>& terrain_estimator_optimizer() const noexcept { return te_adam_; }

  /// One update from a full storage (returns and advantages computed), its randomness drawn
  /// from `rng`: the permutation first, then per minibatch the policy, state-estimator and
  /// contrastive noise (of `config.latent_noise`'s kind).
  PpoUpdateStats update(ActorCritic<S>& m, const RolloutStorage<S>& storage, Rng& rng) {
    if (perm_.empty()) return not_made();
    random_permutation(rng, perm_);
    const ReparamNoise kind = config_.latent_noise;
    PpoUpdateStats stats = run(m, storage, [&rng, kind](LatentDraw, Index, Index, MatrixRef<S> eps) {
      draw_reparam_noise<S>(rng, kind, eps);
    });
    replay(m, storage, rng, stats);
    return stats;
  }

  /// One update with the caller's permutation (of 0 .. n_minibatches m - 1) and noise.
  PpoUpdateStats update(ActorCritic<S>& m, const RolloutStorage<S>& storage,
                        const std::vector<Index>& permutation, const LatentNoiseSource<S>& noise) {
    if (perm_.empty()) return not_made();
    const Index n = static_cast<Index>(perm_.size());
    std::vector<char> seen(perm_.size(), 0);
    for (Index i : permutation)
      if (i < 0 || i >= n || seen[static_cast<std::size_t>(i)]++ != 0 ||
          permutation.size() != perm_.size()) {
        PpoUpdateStats bad;
        bad.status = make_error(ErrorCode::InvalidArgument, "permutation",
                                "a permutation of 0 .. " + std::to_string(n - 1),
                                "size " + std::to_string(permutation.size()) + " or a repeated/out-of-range index");
        bad.learning_rate = lr_;
        return bad;
      }
    perm_ = permutation;
    PpoUpdateStats stats = run(m, storage, noise);
    replay(m, storage, replay_rng_, stats);
    return stats;
  }

 private:
  PpoUpdateStats not_made() const {
    PpoUpdateStats bad;
    bad.status = make_error(ErrorCode::InvalidArgument, "CmoePpo", "a trainer made for a model",
                            "a default-constructed trainer");
    return bad;
  }

  // The storage and the model must be the ones this trainer was made for.
  Status check(ActorCritic<S>& m, const RolloutStorage<S>& st) {
    const ObservationLayout L = m.layout();
    auto bad = [](const char* what, Index want, Index got) {
      return make_error(ErrorCode::InvalidArgument, what, std::to_string(want), std::to_string(got),
                        "CmoePpo::update: the storage or model differs from the one it was made for");
    };
    if (st.size() != batch_) return bad("storage/size", batch_, st.size());
    if (!st.full()) return bad("storage/step", st.n_steps, st.step);
    if (st.n_actor_obs() != L.actor_size) return bad("storage/n_actor_obs", L.actor_size, st.n_actor_obs());
    if (st.n_critic_obs() != L.critic_size)
      return bad("storage/n_critic_obs", L.critic_size, st.n_critic_obs());
    if (st.n_actions() != m.n_actions()) return bad("storage/n_actions", m.n_actions(), st.n_actions());
    if (config_.imitation_coef > 0 && (st.expert_actions.rows() != st.n_actions() || st.expert_actions.cols() != batch_))
      return make_error(ErrorCode::InvalidArgument, "storage/expert_actions", "the expert's actions of every sample",
                        std::to_string(st.expert_actions.cols()) + " columns",
                        "CmoePpo::update: imitation_coef > 0 needs an environment with an expert");
    if (obs_.rows() != L.actor_size || !adam_.matches(detail::policy_tensors(tensors(m)),
                                                      detail::policy_tensors(tensors(grad_))))
      return make_error(ErrorCode::InvalidArgument, "model", "the model the trainer was made for",
                        "a model of another layout");
    return {};
  }

  template <class Noise>
  PpoUpdateStats run(ActorCritic<S>& m, const RolloutStorage<S>& st, const Noise& noise) {
    if (Status s = check(m, st); !s) {
      PpoUpdateStats bad;
      bad.status = s;
      bad.learning_rate = lr_;
      return bad;
    }
    const PpoConfig& c = config_;
    const ObservationLayout L = m.layout();
    const bool has_te = m.config.has_terrain_estimator(), has_c = m.config.has_contrastive();
    const Index B = mb_;
    auto params = detail::policy_tensors(tensors(m));
    auto grads = detail::policy_tensors(tensors(grad_));
    const bool policy = c.train_policy;  // false: the critics alone (a value warm-up)
    if (!policy) {
      params = detail::critic_tensors(params);
      grads = detail::critic_tensors(grads);
    }
    auto se_params = tensors(m.state_estimator);
    auto se_grads = tensors(se_grad_);
    TensorList<S> te_params, te_grads;
    if (has_te) {
      te_params = tensors(m.terrain_estimator);
      te_grads = tensors(te_grad_);
    }
    PpoUpdateStats stats;
    stats.gate_weight_mean.assign(static_cast<std::size_t>(m.n_experts()), 0.0);
    const bool sample = c.sample_policy_latent;

    for (Index epoch = 0; epoch < c.n_epochs; ++epoch) {
      for (Index k = 0; k < c.n_minibatches; ++k) {
        const Index* idx = perm_.data() + k * B;
        detail::gather_columns(st.actor_obs, idx, B, obs_);
        detail::gather_columns(st.critic_obs, idx, B, critic_);
        detail::gather_columns(st.next_critic_obs, idx, B, next_critic_);
        detail::gather_columns(st.actions, idx, B, actions_);
        detail::gather_columns(st.action_mean, idx, B, old_mu_);
        detail::gather_columns(st.action_std, idx, B, old_sigma_);
        detail::gather_columns(st.log_probs, idx, B, old_logp_);
        detail::gather_columns(st.values, idx, B, old_value_);
        detail::gather_columns(st.returns, idx, B, returns_);
        detail::gather_columns(st.advantages, idx, B, adv_);
        const bool imitate = c.imitation_coef > 0;
        if (imitate) detail::gather_columns(st.expert_actions, idx, B, expert_);

        // 1. the current policy on the minibatch
        if (sample) noise(LatentDraw::Policy, epoch, k, eps_policy_);
        const ConstMatrixRef<S> eps_p = eps_policy_;
        act(m, ws_, obs_, {}, sample ? &eps_p : nullptr);
        const auto mu = action_mean(ws_);
        const ConstMatrixRef<S> sigma = m.std;
        gaussian_log_prob<S>(mu, sigma, actions_, logp_);
        gaussian_entropy<S>(sigma, entropy_);
        const auto value = evaluate(m, ws_, critic_);
        {
          const auto w = gate_weights(ws_);
          for (Index i = 0; i < w.rows(); ++i)
            stats.gate_weight_mean[static_cast<std::size_t>(i)] +=
                static_cast<double>(w.row(i).template cast<double>().sum());
        }

        // 2. learning rate from the KL to the acting policy
        gaussian_kl<S>(old_mu_, old_sigma_, mu, sigma, kl_);
        const double kl_mean = kl_.template cast<double>().mean();
        if (policy) lr_ = adapt_learning_rate(lr_, kl_mean, c);

        // 3. the estimators, each with its own optimiser
        StateEstimatorLoss se;
        if (policy) {
          noise(LatentDraw::StateEstimator, epoch, k, eps_state_);
          set_zero(se_grad_);
          se = state_estimator_loss(
              m.state_estimator, ws_.state, obs_.topRows(L.history_size),
              critic_.middleRows(L.critic_velocity_offset, m.state_estimator.n_velocity()),
              next_critic_.middleRows(L.next_target_offset, L.next_target_size), eps_state_,
              c.kld_weight, &se_grad_);
          estimator_step(se_adam_, se_params, se_grads, se.total, stats);
        }
        double te_loss = 0.0;
        if (has_te && policy) {
          set_zero(te_grad_);
          const auto heights = obs_.middleRows(L.heights_offset, L.n_heights);
          const auto truth = critic_.middleRows(L.critic_heights_offset, L.n_heights);
          te_loss = terrain_estimator_loss(m.terrain_estimator, ws_.terrain, heights,
                                           c.terrain_target == AeTarget::Input ? heights : truth,
                                           &te_grad_);
          estimator_step(te_adam_, te_params, te_grads, te_loss, stats);
        }

        // 4. - 5. the main loss and its gradient
        set_zero(grad_);
        double c_loss = 0.0;
        if (has_c && policy) {
          normalize_prototypes(m.contrastive);
          ContrastiveOptions co = c.contrastive;
          co.train_prototypes =
              co.train_prototypes && prototypes_trainable(updates_, c.freeze_prototypes_updates);
          if (sample) noise(LatentDraw::Contrastive, epoch, k, eps_contrastive_);
          const ConstMatrixRef<S> eps_c = eps_contrastive_;
          const ContrastiveLoss cl =
              contrastive_loss(m, ws_, obs_, co, &grad_, sample ? &eps_c : nullptr);
          c_loss = cl.loss;
          if (!cl.status.ok() && stats.status.ok()) stats.status = cl.status;
          // nothing else is in the gradient yet: scaling all of it scales the contrastive part
          if (c.contrastive_coef != 1.0)
            for (const auto& g : tensors(grad_)) g.flat() *= static_cast<S>(c.contrastive_coef);
        }
        const Eigen::Map<const Matrix<S>> logp_row(logp_.data(), 1, B);
        MatrixRef<S> d_logp_row = d_logp_;
        MatrixRef<S> d_value_row = d_value_;
        const SurrogateLoss surr = surrogate_loss<S>(logp_row, old_logp_, adv_, c.clip, &d_logp_row);
        const double v_loss =
            value_loss<S>(value, old_value_, returns_, c.clip, c.clipped_value_loss, &d_value_row);
        const double entropy_mean = entropy_.template cast<double>().mean();
        const double im_loss = imitate ? mse<S>(mu, expert_) : 0.0;
        const double total = policy ? surr.loss + c.value_coef * v_loss + c.contrastive_coef * c_loss -
                                          c.entropy_coef * entropy_mean + c.imitation_coef * im_loss
                                    : c.value_coef * v_loss;

        if (policy) {
          // logp -> mu, std; entropy -> std
          gaussian_log_prob_backward<S>(mu, sigma, actions_, Eigen::Map<const Vector<S>>(d_logp_.data(), B),
                                        d_mu_, d_sigma_);
          d_entropy_.setConstant(static_cast<S>(-c.entropy_coef / static_cast<double>(B)));
          gaussian_entropy_backward<S>(sigma, d_entropy_, d_sigma_entropy_);
          if (c.learn_std) {
            grad_.std += d_sigma_ + d_sigma_entropy_;
          } else {
            grad_.std.setZero();
          }
          if (imitate) {
            mse_backward<S>(mu, expert_, d_imitation_, static_cast<S>(c.imitation_coef));
            d_mu_ += d_imitation_;
          }
          actor_backward(m, ws_, d_mu_, grad_);
        }
        d_value_ *= static_cast<S>(c.value_coef);
        critic_backward(m, ws_, d_value_, grad_);

        const double norm = clip_grad_norm(grads, c.max_grad_norm);
        if (std::isfinite(total) && std::isfinite(norm)) {
          Adam<S>& opt = policy ? adam_ : critic_adam_;
          opt.options.lr = lr_;
          opt.step(params, grads);
        } else {
          ++stats.n_skipped;
          if (stats.status.ok())
            stats.status = make_error(ErrorCode::NonFinite, "ppo/update", "finite loss and gradient",
                                      std::isfinite(total) ? "non-finite gradient" : "non-finite loss",
                                      "epoch " + std::to_string(epoch) + ", minibatch " +
                                          std::to_string(k) + ": step skipped");
        }
        ++stats.n_steps;
        stats.surrogate_loss += surr.loss;
        stats.clip_fraction += surr.clip_fraction;
        stats.value_loss += v_loss;
        stats.entropy += entropy_mean;
        stats.contrastive_loss += c_loss;
        stats.total_loss += total;
        stats.state_estimator_loss += se.total;
        stats.velocity_loss += se.velocity;
        stats.reconstruction_loss += se.reconstruction;
        stats.kld += se.kld;
        stats.terrain_estimator_loss += te_loss;
        stats.imitation_loss += im_loss;
        stats.kl_mean += kl_mean;
        stats.grad_norm += norm;
      }
    }
    const double n = static_cast<double>(stats.n_steps);
    for (double* v : {&stats.surrogate_loss, &stats.clip_fraction, &stats.value_loss, &stats.entropy,
                      &stats.contrastive_loss, &stats.total_loss, &stats.state_estimator_loss,
                      &stats.velocity_loss, &stats.reconstruction_loss, &stats.kld,
                      &stats.terrain_estimator_loss, &stats.imitation_loss, &stats.kl_mean, &stats.grad_norm})
      *v /= n;
    for (double& w : stats.gate_weight_mean) w /= n * static_cast<double>(B);
    stats.learning_rate = lr_;
    ++updates_;
    return stats;
  }

  // DAgger's aggregation: the update's samples into the ring buffer, then the replay steps
  // (not after an update that refused its storage or model)
  void replay(ActorCritic<S>& m, const RolloutStorage<S>& st, Rng& rng, PpoUpdateStats& stats) {
    const PpoConfig& c = config_;
    const Index cap = replay_obs_.cols();
    if (cap == 0 || !(c.imitation_coef > 0) || (!stats.status.ok() && stats.n_steps == 0)) return;
    for (Index j = 0; j < st.size(); ++j) {
      // a sample with a non-finite observation or label stays out (it would poison every step)
      if (!st.actor_obs.col(j).allFinite() || !st.expert_actions.col(j).allFinite()) continue;
      replay_obs_.col(replay_next_) = st.actor_obs.col(j);
      replay_labels_.col(replay_next_) = st.expert_actions.col(j);
      replay_next_ = (replay_next_ + 1) % cap;
      replay_count_ = std::min(replay_count_ + 1, cap);
    }
    stats.replay_samples = replay_count_;
    if (replay_count_ == 0 || !c.train_policy) return;  // (a value warm-up only fills the buffer)
    auto params = detail::policy_tensors(tensors(m));
    auto grads = detail::policy_tensors(tensors(grad_));
    double loss_sum = 0;
    for (Index s = 0; s < c.imitation_replay_steps; ++s) {
      for (Index j = 0; j < mb_; ++j) {
        const Index i = static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(replay_count_)));
        obs_.col(j) = replay_obs_.col(i);
        expert_.col(j) = replay_labels_.col(i);
      }
      set_zero(grad_);
      const double loss = imitation_loss_gradient(m, ws_, obs_, expert_, c.imitation_coef, grad_, d_imitation_);
      const double norm = clip_grad_norm(grads, c.max_grad_norm);
      if (std::isfinite(loss) && std::isfinite(norm)) {
        replay_adam_.options.lr = lr_;
        replay_adam_.step(params, grads);
        loss_sum += loss / c.imitation_coef;
        ++stats.replay_steps;
      } else if (stats.status.ok()) {
        stats.status = make_error(ErrorCode::NonFinite, "ppo/replay", "finite loss and gradient", "non-finite",
                                  "replay step " + std::to_string(s) + " skipped");
      }
    }
    if (stats.replay_steps > 0) stats.replay_loss = loss_sum / static_cast<double>(stats.replay_steps);
  }

  Matrix<S> replay_ordered(const Matrix<S>& ring) const {
    const Index cap = ring.cols();
    Matrix<S> out(ring.rows(), replay_count_);
    const Index first = replay_count_ < cap ? 0 : replay_next_;
    for (Index j = 0; j < replay_count_; ++j) out.col(j) = ring.col((first + j) % cap);
    return out;
  }

  void estimator_step(Adam<S>& opt, const TensorList<S>& p, const TensorList<S>& g, double loss,
                      PpoUpdateStats& stats) {
    const double norm = clip_grad_norm(g, config_.estimator_max_grad_norm);
    if (std::isfinite(loss) && std::isfinite(norm)) {
      opt.options.lr = lr_;
      opt.step(p, g);
    } else if (stats.status.ok()) {
      stats.status = make_error(ErrorCode::NonFinite, "ppo/estimators", "finite loss and gradient",
                                "non-finite", "estimator step skipped");
    }
  }

  PpoConfig config_;
  double lr_ = 1e-3;
  Index batch_ = 0, mb_ = 0;
  std::int64_t updates_ = 0;
  ActorCriticGrad<S> grad_;
  Adam<S> adam_;
  Adam<S> critic_adam_;  ///< the critics alone (train_policy false)
  StateEstimatorGrad<S> se_grad_;
  Adam<S> se_adam_;
  TerrainEstimatorGrad<S> te_grad_;
  Adam<S> te_adam_;
  ActorCriticWorkspace<S> ws_;
  Matrix<S> obs_, critic_, next_critic_, actions_, old_mu_, old_sigma_, d_mu_, expert_, d_imitation_;
  Matrix<S> replay_obs_, replay_labels_;  ///< the replay ring (imitation_replay columns)
  Index replay_next_ = 0, replay_count_ = 0;
  Adam<S> replay_adam_;
  Rng replay_rng_{0x5eed5eedULL};  ///< the replay's indices when the caller gives the noise
  Matrix<S> old_logp_, old_value_, returns_, adv_, d_logp_, d_value_;  // (1 x m)
  Vector<S> logp_, entropy_, kl_, d_entropy_;                          // (m)
  Vector<S> d_sigma_, d_sigma_entropy_;
  Matrix<S> eps_policy_, eps_state_, eps_contrastive_;
  std::vector<Index> perm_;
};

/// Checks that `env` fits `model` (observation and action sizes).
template <class S>
Status validate_env_for(const ActorCritic<S>& model, const EnvSpec& env) {
  if (Status s = validate(env); !s) return s;
  const ObservationLayout L = model.layout();
  auto mismatch = [](const char* what, Index want, Index got) {
    return make_error(ErrorCode::InvalidArgument, what, std::to_string(want), std::to_string(got),
                      "the environment does not fit the model's observation layout");
  };
  if (env.n_actor_obs != L.actor_size) return mismatch("n_actor_obs", L.actor_size, env.n_actor_obs);
  if (env.n_critic_obs != L.critic_size)
    return mismatch("n_critic_obs", L.critic_size, env.n_critic_obs);
  if (env.n_actions != model.n_actions()) return mismatch("n_actions", model.n_actions(), env.n_actions);
  return {};
}

/// A checked `CmoePpo` for rollouts of `n_envs` x `config.n_steps` samples.
template <class S>
Result<CmoePpo<S>> make_cmoe_ppo(const ActorCritic<S>& model, const PpoConfig& config,
                                 Index n_envs) {
  if (Status s = validate(config); !s) return s.error();
  if (Status s = validate(model.config); !s) return s.error();
  if (n_envs < 1 || n_envs > (Index(1) << 24))
    return make_error(ErrorCode::OutOfRange, "n_envs", "in [1, 2^24]", std::to_string(n_envs));
  const Index batch = n_envs * config.n_steps;
  if (batch < config.n_minibatches)
    return make_error(ErrorCode::InvalidArgument, "n_minibatches",
                      "at most n_envs x n_steps = " + std::to_string(batch),
                      std::to_string(config.n_minibatches));
  return CmoePpo<S>(model, config, batch);
}

}  // namespace cmoe
