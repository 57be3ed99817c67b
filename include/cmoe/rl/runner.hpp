// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// On-policy training loop: collect n_steps of every environment with the current policy, then
/// one `CmoePpo` update (rsl_rl's OnPolicyRunner.learn, one iteration per call).
///
/// Collection samples a ~ Normal(mu, std) with the policy in training mode (z_H sampled when
/// `sample_policy_latent`, as the authors' runner does), records values, log-probabilities,
/// rewards (with the time-out bootstrap) and next critic observations, and bootstraps the last
/// values from a fresh act() on the final observations. (The authors' compute_returns reuses the
/// gate weights of the previous step's act(); here the final values use the final observations'
/// own weights.) Episode returns and lengths are tracked across iterations.
///
/// Imitation (`imitation_coef` > 0, an environment with an expert): at every step the
/// environment's expert labels the states the policy visits (the policy drives: DAgger), and
/// the update adds imitation_coef mse(mu, label) to its loss. With an expert share f
/// (set_expert_share) the expert takes part in acting, in one of two ways (`ExpertMix`):
///   - Environments: the first round(f N) environments act on the expert's label plus the
///     policy's exploration noise instead of the policy's mean, the others on the policy's
///     sample (the states stay near the expert's walk while the policy learns it);
///   - Actions: every environment acts on f label + (1 - f) mu plus the noise (DAgger's
///     mixture policy: the states drift from the expert's towards the learner's as f falls,
///     and the labels the learner needs are those of states it nearly reaches itself).
/// Samples the expert took part in teach the imitation and value losses only: the storage
/// records the policy's own sampled action with its log-probability and a zero advantage, so
/// that PPO's ratio stays finite and its surrogate ignores them. The observation's action
/// entries show the executed action by default; with `ExpertObserved::Policy`
/// (set_expert_observed, VecEnv::set_observed_actions) they show the policy's own sample
/// there, so that the history the learner reads holds its own actions rather than the
/// expert's share of them (from which it could learn to continue the expert's last actions).

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/gaussian.hpp"
#include "cmoe/policy/actor_critic.hpp"
#include "cmoe/rl/cmoe_ppo.hpp"
#include "cmoe/rl/env.hpp"
#include "cmoe/rl/gae.hpp"
#include "cmoe/rl/rollout_storage.hpp"

#include <chrono>  // steady_clock
#include <cmath>   // isfinite, lround
#include <limits>  // numeric_limits
#include <string>  // to_string
#include <vector>  // vector

namespace cmoe {

/// One iteration: the update's statistics and the episodes that ended during collection.
struct IterationStats {
  PpoUpdateStats update;
  Index n_episodes = 0;              ///< episodes that ended during this collection
  double mean_episode_return = 0;    ///< their mean undiscounted return (NaN when none ended)
  double mean_episode_length = 0;    ///< their mean length in steps
  double mean_reward = 0;            ///< mean reward per step over the collection
  double collection_seconds = 0;
  double update_seconds = 0;
};

/// How an expert share takes part in acting (see the file comment).
enum class ExpertMix { Environments, Actions };

/// What the observation shows as the action where the expert takes part in acting (see the
/// file comment).
enum class ExpertObserved { Executed, Policy };

inline const char* to_string(ExpertObserved o) noexcept { return o == ExpertObserved::Policy ? "policy" : "executed"; }

inline const char* to_string(ExpertMix m) noexcept { return m == ExpertMix::Actions ? "actions" : "environments"; }

template <class S>
class OnPolicyRunner {
 public:
  /// `model` and `env` must outlive the runner; the env must fit the model
  /// (`validate_env_for`) and the config must validate.
  OnPolicyRunner(ActorCritic<S>& model, VecEnv<S>& env, const PpoConfig& config)
      : model_(&model), env_(&env), config_(config) {
    const EnvSpec spec = env.spec();
    CMOE_ASSERT(validate_env_for(model, spec).ok(), "OnPolicyRunner: the env does not fit the model");
    N_ = spec.n_envs;
    ppo_ = CmoePpo<S>(model, config, N_ * config.n_steps);
    storage_ = make_rollout_storage<S>(spec, config.n_steps);
    buffers_ = make_env_buffers<S>(spec);
    ws_ = make_workspace(model, N_, WorkspaceKind::Training);
    actions_ = labels_ = Matrix<S>::Zero(spec.n_actions, N_);
    logp_ = Vector<S>::Zero(N_);
    eps_ = Matrix<S>::Zero(model.state_estimator.n_latent(), N_);
    episode_return_.assign(static_cast<std::size_t>(N_), 0.0);
    episode_length_.assign(static_cast<std::size_t>(N_), 0);
  }

  /// Collects one rollout and updates the model. The first call resets the environments.
  IterationStats iterate(Rng& rng) {
    using clock = std::chrono::steady_clock;
    IterationStats it;
    const auto t0 = clock::now();
    if (!started_) {
      env_->reset(rng, buffers_);
      started_ = true;
    }
    const ActorCritic<S>& m = *model_;
    storage_.clear();
    double reward_sum = 0.0, return_sum = 0.0, length_sum = 0.0;
    for (Index t = 0; t < config_.n_steps; ++t) {
      policy_step(m, rng);
      const ConstMatrixRef<S> sigma = m.std;
      gaussian_sample<S>(rng, action_mean(ws_), sigma, actions_);
      gaussian_log_prob<S>(action_mean(ws_), sigma, actions_, logp_);
      const auto values = evaluate(m, ws_, buffers_.critic_obs);
      bool driven = false;
      if ((imitating() || n_driven_ > 0) && env_->expert_actions(labels_)) {
        if (imitating()) record_expert_actions<S>(storage_, labels_);
        if (n_driven_ > 0) {  // the expert's label (or its share of the mean) with the policy's noise
          driven = true;
          executed_ = actions_;
          const S f = mix_ == ExpertMix::Actions ? static_cast<S>(share_) : S(1);
          for (Index e = 0; e < n_driven_; ++e) executed_.col(e) += f * (labels_.col(e) - action_mean(ws_).col(e));
          if (observed_ == ExpertObserved::Policy) (void)env_->set_observed_actions(actions_);  // checked when set
        }
      }
      record_action<S>(storage_, buffers_.actor_obs, buffers_.critic_obs, actions_, action_mean(ws_),
                       sigma, values, Eigen::Map<const Matrix<S>>(logp_.data(), 1, N_));
      env_->step(driven ? executed_ : actions_, rng, buffers_);
      record_outcome(storage_, buffers_, config_.gamma);
      for (Index e = 0; e < N_; ++e) {
        const auto k = static_cast<std::size_t>(e);
        const double r = static_cast<double>(buffers_.reward(0, e));
        reward_sum += r;
        episode_return_[k] += r;
        ++episode_length_[k];
        if (buffers_.done(e)) {
          return_sum += episode_return_[k];
          length_sum += static_cast<double>(episode_length_[k]);
          ++it.n_episodes;
          episode_return_[k] = 0.0;
          episode_length_[k] = 0;
        }
      }
    }
    policy_step(m, rng);
    const auto last_values = evaluate(m, ws_, buffers_.critic_obs);
    compute_returns(storage_, last_values, config_.gamma, config_.lambda,
                    config_.normalize_advantages);
    if (n_driven_ > 0)  // the expert's samples out of the surrogate
      for (Index t = 0; t < config_.n_steps; ++t) storage_.advantages.middleCols(storage_.column(t), n_driven_).setZero();
    const auto t1 = clock::now();
    it.update = ppo_.update(*model_, storage_, rng);
    const auto t2 = clock::now();
    it.mean_reward = reward_sum / static_cast<double>(N_ * config_.n_steps);
    it.mean_episode_return = it.n_episodes > 0 ? return_sum / double(it.n_episodes)
                                               : std::numeric_limits<double>::quiet_NaN();
    it.mean_episode_length = it.n_episodes > 0 ? length_sum / double(it.n_episodes)
                                               : std::numeric_limits<double>::quiet_NaN();
    it.collection_seconds = std::chrono::duration<double>(t1 - t0).count();
    it.update_seconds = std::chrono::duration<double>(t2 - t1).count();
    ++iterations_;
    return it;
  }

  CmoePpo<S>& ppo() noexcept { return ppo_; }
  /// The imitation weight from the next iteration on (annealing). Errors: not finite or < 0,
  /// or > 0 with an environment that has no expert.
  Status set_imitation_coef(double c) {
    if (!(std::isfinite(c) && c >= 0))
      return make_error(ErrorCode::OutOfRange, "imitation_coef", ">= 0", std::to_string(c));
    if (c > 0 && !env_->has_expert())
      return make_error(ErrorCode::InvalidArgument, "imitation_coef", "an environment with an expert",
                        "an environment without one");
    ppo_.set_imitation_coef(c);
    return {};
  }
  /// The expert's share in acting from the next iteration on (annealing): of the environments
  /// or of every action (`mix`, see the file comment). Errors: outside [0, 1], or > 0 without
  /// an expert.
  Status set_expert_share(double f, ExpertMix mix = ExpertMix::Environments) {
    if (!(f >= 0 && f <= 1)) return make_error(ErrorCode::OutOfRange, "expert_share", "in [0, 1]", std::to_string(f));
    if (f > 0 && !env_->has_expert())
      return make_error(ErrorCode::InvalidArgument, "expert_share", "an environment with an expert",
                        "an environment without one");
    share_ = f;
    mix_ = mix;
    n_driven_ = mix == ExpertMix::Actions ? (f > 0 ? N_ : 0) : static_cast<Index>(std::lround(f * static_cast<double>(N_)));
    return {};
  }
  double expert_share() const noexcept { return share_; }
  /// What the observation shows as the action where the expert takes part (see the file
  /// comment). Error: `Policy` on an environment without VecEnv::set_observed_actions.
  Status set_expert_observed(ExpertObserved o) {
    if (o == ExpertObserved::Policy && !env_->supports_observed_actions())
      return make_error(ErrorCode::InvalidArgument, "expert_observed", "an environment with set_observed_actions",
                        "one without");
    observed_ = o;
    return {};
  }
  ExpertObserved expert_observed() const noexcept { return observed_; }
  ExpertMix expert_mix() const noexcept { return mix_; }
  const RolloutStorage<S>& storage() const noexcept { return storage_; }
  Index iterations() const noexcept { return iterations_; }

 private:
  bool imitating() const noexcept { return ppo_.config().imitation_coef > 0; }

  void policy_step(const ActorCritic<S>& m, Rng& rng) {
    if (config_.sample_policy_latent) {
      draw_reparam_noise<S>(rng, config_.latent_noise, eps_);
      const ConstMatrixRef<S> eps = eps_;
      act(m, ws_, buffers_.actor_obs, {}, &eps);
    } else {
      act(m, ws_, buffers_.actor_obs);
    }
  }

  ActorCritic<S>* model_;
  VecEnv<S>* env_;
  PpoConfig config_;
  Index N_ = 0;
  Index n_driven_ = 0;  ///< environments the expert takes part in (the first ones)
  double share_ = 0;
  ExpertMix mix_ = ExpertMix::Environments;
  ExpertObserved observed_ = ExpertObserved::Executed;
  CmoePpo<S> ppo_;
  RolloutStorage<S> storage_;
  EnvBuffers<S> buffers_;
  ActorCriticWorkspace<S> ws_;
  Matrix<S> actions_, labels_, executed_;
  Vector<S> logp_;
  Matrix<S> eps_;
  std::vector<double> episode_return_;
  std::vector<Index> episode_length_;
  bool started_ = false;
  Index iterations_ = 0;
};

/// A checked runner: the config and the model validate and the env fits the model.
template <class S>
Result<OnPolicyRunner<S>> make_on_policy_runner(ActorCritic<S>& model, VecEnv<S>& env,
                                                const PpoConfig& config) {
  if (Status s = validate(config); !s) return s.error();
  if (Status s = validate(model.config); !s) return s.error();
  if (Status s = validate_env_for(model, env.spec()); !s) return s.error();
  if (config.imitation_coef > 0 && !env.has_expert())
    return make_error(ErrorCode::InvalidArgument, "imitation_coef", "an environment with an expert",
                      "an environment without one");
  const Index batch = env.spec().n_envs * config.n_steps;
  if (batch < config.n_minibatches)
    return make_error(ErrorCode::InvalidArgument, "n_minibatches",
                      "at most n_envs x n_steps = " + std::to_string(batch),
                      std::to_string(config.n_minibatches));
  return OnPolicyRunner<S>(model, env, config);
}

}  // namespace cmoe
