// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Rollout storage for N environments x T steps, sized once. Sample (step t, environment e) is
/// column t N + e of every buffer, so one step is a contiguous block of N columns and a
/// minibatch is a gather of columns.
///
/// Per sample: the actor and critic observations the action was chosen from, the next critic
/// observation (the state estimator's target; for an environment that ended, the one reached
/// before its reset), the action, its mean and standard deviation and log-probability under the
/// acting policy, the value, the reward (plus gamma V(s_t) on a time-out, rsl_rl's bootstrap),
/// the done flag (terminated or truncated) and the time-out flag. `compute_returns` (gae.hpp)
/// fills returns and advantages.

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/rl/env.hpp"

namespace cmoe {

template <class S>
struct RolloutStorage {
  Index n_envs = 0;
  Index n_steps = 0;
  Index step = 0;  ///< steps recorded so far

  Matrix<S> actor_obs;        ///< (n_actor_obs x T N)
  Matrix<S> critic_obs;       ///< (n_critic_obs x T N)
  Matrix<S> next_critic_obs;  ///< (n_critic_obs x T N)
  Matrix<S> actions;          ///< (n_actions x T N)
  Matrix<S> action_mean;      ///< (n_actions x T N)
  Matrix<S> action_std;       ///< (n_actions x T N)
  Matrix<S> log_probs;        ///< (1 x T N)
  Matrix<S> values;           ///< (1 x T N)
  Matrix<S> rewards;          ///< (1 x T N), time-out bootstrap included
  Matrix<S> dones;            ///< (1 x T N) 1 when the episode ended at this step
  Matrix<S> timeouts;         ///< (1 x T N) 1 when it ended by truncation
  Matrix<S> returns;          ///< (1 x T N)
  Matrix<S> advantages;       ///< (1 x T N)
  Matrix<S> expert_actions;   ///< (n_actions x T N) imitation labels; empty (0 columns) without

  Index size() const noexcept { return n_envs * n_steps; }
  bool full() const noexcept { return step == n_steps; }
  void clear() noexcept { step = 0; }
  Index n_actor_obs() const noexcept { return actor_obs.rows(); }
  Index n_critic_obs() const noexcept { return critic_obs.rows(); }
  Index n_actions() const noexcept { return actions.rows(); }
  /// The first column of step t.
  Index column(Index t) const noexcept { return t * n_envs; }
};

/// Storage for `spec.n_envs` environments and `n_steps` steps.
template <class S>
RolloutStorage<S> make_rollout_storage(const EnvSpec& spec, Index n_steps) {
  CMOE_ASSERT(validate(spec).ok() && n_steps >= 1, "make_rollout_storage: sizes");
  RolloutStorage<S> r;
  r.n_envs = spec.n_envs;
  r.n_steps = n_steps;
  const Index n = spec.n_envs * n_steps;
  r.actor_obs = Matrix<S>::Zero(spec.n_actor_obs, n);
  r.critic_obs = Matrix<S>::Zero(spec.n_critic_obs, n);
  r.next_critic_obs = Matrix<S>::Zero(spec.n_critic_obs, n);
  r.actions = Matrix<S>::Zero(spec.n_actions, n);
  r.action_mean = Matrix<S>::Zero(spec.n_actions, n);
  r.action_std = Matrix<S>::Zero(spec.n_actions, n);
  for (Matrix<S>* m : {&r.log_probs, &r.values, &r.rewards, &r.dones, &r.timeouts, &r.returns,
                       &r.advantages})
    *m = Matrix<S>::Zero(1, n);
  return r;
}

/// Records what the acting policy produced at the current step for the observations it saw:
/// every argument has N columns; `std` may be one column shared by all environments.
template <class S>
void record_action(RolloutStorage<S>& r, const ConstMatrixRef<S>& actor_obs,
                   const ConstMatrixRef<S>& critic_obs, const ConstMatrixRef<S>& actions,
                   const ConstMatrixRef<S>& mean, const ConstMatrixRef<S>& std,
                   const ConstMatrixRef<S>& values, const ConstMatrixRef<S>& log_probs) noexcept {
  CMOE_ASSERT(r.step < r.n_steps, "record_action: the storage is full");
  const Index c = r.column(r.step), N = r.n_envs;
  CMOE_ASSERT(actor_obs.cols() == N && actions.cols() == N && values.cols() == N,
              "record_action: one column per environment");
  r.actor_obs.middleCols(c, N) = actor_obs;
  r.critic_obs.middleCols(c, N) = critic_obs;
  r.actions.middleCols(c, N) = actions;
  r.action_mean.middleCols(c, N) = mean;
  if (std.cols() == 1) {
    r.action_std.middleCols(c, N).colwise() = std.col(0);
  } else {
    r.action_std.middleCols(c, N) = std;
  }
  r.values.middleCols(c, N) = values;
  r.log_probs.middleCols(c, N) = log_probs;
}

/// Records the expert's actions at the current step's states (before record_outcome), sizing
/// `expert_actions` on first use.
template <class S>
void record_expert_actions(RolloutStorage<S>& r, const ConstMatrixRef<S>& labels) {
  CMOE_ASSERT(r.step < r.n_steps, "record_expert_actions: the storage is full");
  CMOE_ASSERT(labels.rows() == r.n_actions() && labels.cols() == r.n_envs, "record_expert_actions: shape");
  if (r.expert_actions.rows() != r.n_actions() || r.expert_actions.cols() != r.size())
    r.expert_actions = Matrix<S>::Zero(r.n_actions(), r.size());
  r.expert_actions.middleCols(r.column(r.step), r.n_envs) = labels;
}

/// Records the environment's answer to the current step's actions and advances the step:
/// rewards (plus gamma V(s_t) where the episode was truncated), dones, time-outs and the next
/// critic observation.
template <class S>
void record_outcome(RolloutStorage<S>& r, const EnvBuffers<S>& env, double gamma) noexcept {
  CMOE_ASSERT(r.step < r.n_steps, "record_outcome: the storage is full");
  const Index c = r.column(r.step), N = r.n_envs;
  CMOE_ASSERT(env.n_envs() == N, "record_outcome: environment count");
  r.next_critic_obs.middleCols(c, N) = env.next_critic_obs;
  const S g = static_cast<S>(gamma);
  for (Index e = 0; e < N; ++e) {
    const auto k = static_cast<std::size_t>(e);
    const bool timeout = env.truncated[k] != 0;
    r.rewards(0, c + e) = env.reward(0, e) + (timeout ? g * r.values(0, c + e) : S(0));
    r.dones(0, c + e) = env.done(e) ? S(1) : S(0);
    r.timeouts(0, c + e) = timeout ? S(1) : S(0);
  }
  ++r.step;
}

}  // namespace cmoe
