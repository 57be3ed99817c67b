// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The batched environment interface PPO trains against.
///
/// N environments step together. `step` applies one action per environment (a column) and
/// writes, per environment: the reward, whether the episode terminated (a terminal state: no
/// bootstrap) or was truncated (a time limit: the value of the reached state still counts), the
/// critic observation the step reached before any reset (the state estimator's next-observation
/// target), and the observations the next action is chosen from, which for an environment that
/// just ended are those of its new episode (environments reset themselves).
///
/// Environments draw their randomness from the `Rng` they are given, so a run is reproducible.
/// `sim/` implements this interface for the simulators; `ContextReach` (context_reach.hpp) is a
/// small task for tests and examples.

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"

#include <cstdint>  // uint8_t
#include <string>   // to_string
#include <vector>   // vector

namespace cmoe {

/// Sizes of a batched environment.
struct EnvSpec {
  Index n_envs = 0;
  Index n_actor_obs = 0;   ///< the policy's observation
  Index n_critic_obs = 0;  ///< the critic's (privileged) observation
  Index n_actions = 0;
};

/// Every size is in [1, 2^24].
inline Status validate(const EnvSpec& s) {
  auto check = [](const char* name, Index v) -> Status {
    if (v < 1 || v > (Index(1) << 24))
      return make_error(ErrorCode::OutOfRange, name, "in [1, 2^24]", std::to_string(v), "EnvSpec");
    return {};
  };
  if (Status st = check("n_envs", s.n_envs); !st) return st;
  if (Status st = check("n_actor_obs", s.n_actor_obs); !st) return st;
  if (Status st = check("n_critic_obs", s.n_critic_obs); !st) return st;
  return check("n_actions", s.n_actions);
}

/// What an environment writes on reset and step, sized once by `make_env_buffers`.
template <class S>
struct EnvBuffers {
  Matrix<S> actor_obs;        ///< observations for the next action (n_actor_obs x n_envs)
  Matrix<S> critic_obs;       ///< critic observations for the next action (n_critic_obs x n_envs)
  Matrix<S> next_critic_obs;  ///< critic observations the step reached, before resets
  Matrix<S> reward;           ///< (1 x n_envs)
  std::vector<std::uint8_t> terminated;  ///< 1: the episode ended in a terminal state
  std::vector<std::uint8_t> truncated;   ///< 1: the episode was cut short (time limit)

  Index n_envs() const noexcept { return actor_obs.cols(); }
  bool done(Index e) const noexcept {
    return terminated[static_cast<std::size_t>(e)] != 0 || truncated[static_cast<std::size_t>(e)] != 0;
  }
};

template <class S>
EnvBuffers<S> make_env_buffers(const EnvSpec& s) {
  CMOE_ASSERT(validate(s).ok(), "make_env_buffers: invalid EnvSpec");
  EnvBuffers<S> b;
  b.actor_obs = Matrix<S>::Zero(s.n_actor_obs, s.n_envs);
  b.critic_obs = Matrix<S>::Zero(s.n_critic_obs, s.n_envs);
  b.next_critic_obs = Matrix<S>::Zero(s.n_critic_obs, s.n_envs);
  b.reward = Matrix<S>::Zero(1, s.n_envs);
  b.terminated.assign(static_cast<std::size_t>(s.n_envs), 0);
  b.truncated.assign(static_cast<std::size_t>(s.n_envs), 0);
  return b;
}

/// A batch of environments that reset themselves when an episode ends.
template <class S>
class VecEnv {
 public:
  virtual ~VecEnv() = default;
  virtual EnvSpec spec() const = 0;
  /// Starts a new episode in every environment: fills the observations (next_critic_obs equal
  /// to critic_obs), rewards 0, no flags.
  virtual void reset(Rng& rng, EnvBuffers<S>& out) = 0;
  /// Applies `actions` (n_actions x n_envs) and fills `out` (see the file comment).
  virtual void step(const ConstMatrixRef<S>& actions, Rng& rng, EnvBuffers<S>& out) = 0;
  /// For the next step() only: the observations show `observed` (n_actions x n_envs) as the
  /// actions taken, while the environments execute step()'s actions (imitation with a mixed
  /// action: the learner sees its own actions in its history). False, with nothing changed,
  /// when the environments cannot or `observed` has another shape.
  virtual bool set_observed_actions(const ConstMatrixRef<S>& observed) {
    (void)observed;
    return false;
  }
  /// Whether set_observed_actions() is supported.
  virtual bool supports_observed_actions() const { return false; }
  /// Whether the environments have an expert that labels their states (imitation).
  virtual bool has_expert() const { return false; }
  /// The expert's actions at the current states (n_actions x n_envs, finite); false, with
  /// `out` untouched, when there is no expert or `out` has another shape.
  virtual bool expert_actions(MatrixRef<S> out) {
    (void)out;
    return false;
  }
};

}  // namespace cmoe
