// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// ContextReach: a small continuous-control task with a context the policy has to read, for
/// training tests and examples before a locomotion simulator is in the loop. It speaks the CMoE
/// observation layout (a short history of frames, a small height grid, a privileged critic
/// observation), so every part of the network has a role:
///
///   state        joint positions q (2) and velocities q̇ (2), PD-driven towards 0.5 a:
///                  q̈ = kp (action_scale clip(a) - q) - kd q̇ + d,  semi-implicit Euler, dt
///   context k    one of n_contexts per episode; the target is q* = R_k c, the command c
///                (U[-1, 1]^2 per episode) rotated by 2 pi k / n_contexts. The context shows only
///                in the height grid: cell i is +h when i mod n_contexts == k, else -h, plus
///                Gaussian noise in the actor's copy. Without reading it the best policy stays
///                near 0.
///   disturbance  a constant force d (U[-d_max, d_max]^2 per episode) the history reveals; the
///                critic sees d / d_max and the offset d / kp it causes (its "base_lin_vel",
///                the state estimator's velocity target)
///   reward       exp(-|q - q*|^2 / sigma^2) - action_rate_weight |a - a_prev|^2
///   episode      terminated when |q_i| > q_limit, truncated after episode_length steps
///   expert       expert_actions(): the action whose PD equilibrium is the target,
///                a* = clip((q* - d / kp) / action_scale), for imitation tests
///
/// The frame follows the CMoE order (command x [2, 2, 0.25], angular velocity (zero here),
/// projected gravity (0, 0, -1), q, q̇ x 0.05, last action); the actor observation is the history
/// (newest first) and the noisy heights; the critic's is the frame, the velocity, the
/// disturbance and the noise-free heights. `context_reach_policy(variant)` gives small networks
/// of every variant for it.

#include "cmoe/core/angle.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/policy/actor_critic.hpp"
#include "cmoe/policy/observation.hpp"
#include "cmoe/rl/env.hpp"

#include <algorithm>  // clamp
#include <cmath>      // cos, sin, exp, abs, isfinite
#include <cstdint>    // uint8_t
#include <string>     // to_string
#include <vector>     // vector

namespace cmoe {

struct ContextReachConfig {
  Index n_envs = 64;
  Index n_contexts = 4;
  Index history = 3;        ///< frames in the actor observation
  Index height_rows = 2;    ///< the height grid (rows x cols)
  Index height_cols = 3;
  Index episode_length = 100;
  double dt = 0.05;
  double kp = 25.0;
  double kd = 10.0;
  double action_scale = 0.5;
  double action_clip = 100.0;  ///< as the authors clip actions
  double height_step = 0.1;    ///< h of the context pattern (m, before the x5 scale)
  double height_noise = 0.01;  ///< std of the actor's height noise (m)
  double disturbance = 5.0;    ///< d_max
  double reward_sigma = 0.5;
  double action_rate_weight = 0.01;
  double q_limit = 3.0;
  double init_q = 0.2;  ///< initial q ~ U[-init_q, init_q]^2
  /// reset() starts each environment at a random step of its first episode, so that episodes
  /// end spread over time (rsl_rl's init_at_random_ep_len)
  bool random_start_step = true;
};

inline Status validate(const ContextReachConfig& c) {
  auto bad = [](const char* name, const char* range, double v) {
    return make_error(ErrorCode::OutOfRange, name, range, std::to_string(v), "ContextReachConfig");
  };
  if (c.n_envs < 1 || c.n_envs > (Index(1) << 20)) return bad("n_envs", "in [1, 2^20]", double(c.n_envs));
  if (c.n_contexts < 1 || c.n_contexts > 64) return bad("n_contexts", "in [1, 64]", double(c.n_contexts));
  if (c.history < 1 || c.history > 1000) return bad("history", "in [1, 1000]", double(c.history));
  if (c.height_rows < 1 || c.height_cols < 1 || c.height_rows * c.height_cols > 100000)
    return bad("height_rows x height_cols", "in [1, 100000]", double(c.height_rows * c.height_cols));
  if (c.episode_length < 1) return bad("episode_length", ">= 1", double(c.episode_length));
  for (auto [name, v] : {std::pair<const char*, double>{"dt", c.dt}, {"kp", c.kp},
                         {"reward_sigma", c.reward_sigma}, {"q_limit", c.q_limit},
                         {"action_clip", c.action_clip}})
    if (!(std::isfinite(v) && v > 0.0)) return bad(name, "> 0", v);
  for (auto [name, v] : {std::pair<const char*, double>{"kd", c.kd}, {"action_scale", c.action_scale},
                         {"height_step", c.height_step}, {"height_noise", c.height_noise},
                         {"disturbance", c.disturbance}, {"action_rate_weight", c.action_rate_weight},
                         {"init_q", c.init_q}})
    if (!(std::isfinite(v) && v >= 0.0)) return bad(name, ">= 0", v);
  return {};
}

/// The observation config of the task (2 actions, its history and height grid; the authors'
/// scales).
inline ObservationConfig context_reach_observation(const ContextReachConfig& c = {}) {
  ObservationConfig o;
  o.n_actions = 2;
  o.history = c.history;
  o.height_rows = c.height_rows;
  o.height_cols = c.height_cols;
  return o;
}

/// Small networks of a variant for the task: 4 experts, actors and critics [64, 64], gate [32],
/// estimators and contrastive head scaled down alike (Base: one [128, 128] actor and critic).
inline ActorCriticConfig context_reach_policy(PolicyVariant variant, const ContextReachConfig& c = {}) {
  ActorCriticConfig p;
  p.variant = variant;
  p.observation = context_reach_observation(c);
  const ObservationLayout L = make_observation_layout(p.observation);
  p.state_estimator.n_input = L.history_size;
  p.state_estimator.encoder_hidden = {64, 32};
  p.state_estimator.n_latent = 4;
  p.state_estimator.decoder_hidden = {32};
  p.state_estimator.n_target = L.next_target_size;
  p.terrain_estimator.n_input = L.n_heights;
  p.terrain_estimator.encoder_hidden = {16};
  p.terrain_estimator.n_latent = 3;
  p.terrain_estimator.decoder_hidden = {16};
  p.n_experts = 4;
  p.gate_hidden = {32};
  p.actor_hidden = {64, 64};
  p.critic_hidden = {64, 64};
  p.gate_projector_hidden = {16};
  p.terrain_projector_hidden = {16};
  p.n_embedding = 8;
  p.n_prototypes = 8;
  if (variant == PolicyVariant::Base) {
    p.n_experts = 1;
    p.actor_hidden = {128, 128};
    p.critic_hidden = {128, 128};
  }
  return p;
}

template <class S>
class ContextReach final : public VecEnv<S> {
 public:
  explicit ContextReach(const ContextReachConfig& c = {}) : c_(c) {
    CMOE_ASSERT(validate(c).ok(), "ContextReach: invalid config");
    L_ = make_observation_layout(context_reach_observation(c));
    const auto n = static_cast<std::size_t>(c.n_envs);
    envs_.resize(n);
    history_ = Matrix<S>::Zero(L_.history_size, c.n_envs);
    frame_scale_ = frame_scales(L_).template cast<S>();
    frame_ = Vector<S>::Zero(L_.frame_size);
  }

  EnvSpec spec() const override {
    return EnvSpec{c_.n_envs, L_.actor_size, L_.critic_size, 2};
  }
  const ContextReachConfig& config() const noexcept { return c_; }
  const ObservationLayout& layout() const noexcept { return L_; }
  bool has_expert() const override { return true; }
  bool expert_actions(MatrixRef<S> out) override {
    if (out.rows() != 2 || out.cols() != c_.n_envs) return false;
    for (Index e = 0; e < c_.n_envs; ++e) {
      const Env& s = envs_[static_cast<std::size_t>(e)];
      for (int i = 0; i < 2; ++i)
        out(i, e) = static_cast<S>(std::clamp((s.target[i] - s.d[i] / c_.kp) / c_.action_scale, -c_.action_clip, c_.action_clip));
    }
    return true;
  }
  /// The context of environment e's current episode.
  Index context(Index e) const noexcept { return envs_[static_cast<std::size_t>(e)].context; }

  void reset(Rng& rng, EnvBuffers<S>& out) override {
    for (Index e = 0; e < c_.n_envs; ++e) {
      start_episode(e, rng);
      if (c_.random_start_step)
        envs_[static_cast<std::size_t>(e)].t =
            static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(c_.episode_length)));
      write_observations(e, rng, out, true);
      out.next_critic_obs.col(e) = out.critic_obs.col(e);
      out.reward(0, e) = S(0);
      out.terminated[static_cast<std::size_t>(e)] = 0;
      out.truncated[static_cast<std::size_t>(e)] = 0;
    }
  }

  void step(const ConstMatrixRef<S>& actions, Rng& rng, EnvBuffers<S>& out) override {
    CMOE_ASSERT(actions.rows() == 2 && actions.cols() == c_.n_envs, "ContextReach: actions shape");
    for (Index e = 0; e < c_.n_envs; ++e) {
      Env& s = envs_[static_cast<std::size_t>(e)];
      double a[2], rate = 0.0;
      for (int i = 0; i < 2; ++i) {
        const double raw = static_cast<double>(actions(i, e));
        // a non-finite action is treated as 0 (and costs the full action-rate penalty)
        a[i] = std::isfinite(raw) ? std::clamp(raw, -c_.action_clip, c_.action_clip) : 0.0;
        const double da = a[i] - s.last_action[i];
        rate += da * da;
      }
      double err = 0.0;
      for (int i = 0; i < 2; ++i) {
        const double target = c_.action_scale * a[i];
        const double acc = c_.kp * (target - s.q[i]) - c_.kd * s.qd[i] + s.d[i];
        s.qd[i] += c_.dt * acc;
        s.q[i] += c_.dt * s.qd[i];
        s.last_action[i] = a[i];
        const double dq = s.q[i] - s.target[i];
        err += dq * dq;
      }
      ++s.t;
      const double r = std::exp(-err / (c_.reward_sigma * c_.reward_sigma)) -
                       c_.action_rate_weight * rate;
      const bool fell = !(std::abs(s.q[0]) <= c_.q_limit && std::abs(s.q[1]) <= c_.q_limit);
      const bool timeout = !fell && s.t >= c_.episode_length;
      out.reward(0, e) = static_cast<S>(r);
      out.terminated[static_cast<std::size_t>(e)] = fell ? 1 : 0;
      out.truncated[static_cast<std::size_t>(e)] = timeout ? 1 : 0;
      write_observations(e, rng, out, false);
      out.next_critic_obs.col(e) = out.critic_obs.col(e);
      if (fell || timeout) {
        start_episode(e, rng);
        write_observations(e, rng, out, true);
      }
    }
  }

 private:
  struct Env {
    double q[2] = {0, 0}, qd[2] = {0, 0}, last_action[2] = {0, 0};
    double command[2] = {0, 0}, target[2] = {0, 0}, d[2] = {0, 0};
    Index context = 0;
    Index t = 0;
  };

  void start_episode(Index e, Rng& rng) {
    Env& s = envs_[static_cast<std::size_t>(e)];
    s = Env{};
    s.context = static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(c_.n_contexts)));
    for (int i = 0; i < 2; ++i) {
      s.q[i] = rng.uniform(-c_.init_q, c_.init_q);
      s.command[i] = rng.uniform(-1.0, 1.0);
      s.d[i] = rng.uniform(-c_.disturbance, c_.disturbance);
    }
    const double angle = 2.0 * kPi * static_cast<double>(s.context) /
                         static_cast<double>(c_.n_contexts);
    const double cs = std::cos(angle), sn = std::sin(angle);
    s.target[0] = cs * s.command[0] - sn * s.command[1];
    s.target[1] = sn * s.command[0] + cs * s.command[1];
  }

  // Writes env e's frame into its history (newest first; a new episode fills every slot) and its
  // actor and critic observations.
  void write_observations(Index e, Rng& rng, EnvBuffers<S>& out, bool new_episode) {
    const Env& s = envs_[static_cast<std::size_t>(e)];
    const Index F = L_.frame_size, H = c_.history, n_h = L_.n_heights;
    auto frame = frame_.head(F);
    frame.setZero();
    Index at = 0;
    frame(at++) = static_cast<S>(s.command[0]);
    frame(at++) = static_cast<S>(s.command[1]);
    frame(at++) = S(0);  // yaw rate command
    at += 3;             // angular velocity: zero
    frame(at + 2) = S(-1);
    at += 3;  // projected gravity
    for (int i = 0; i < 2; ++i) frame(at + i) = static_cast<S>(s.q[i]);
    at += 2;
    for (int i = 0; i < 2; ++i) frame(at + i) = static_cast<S>(s.qd[i]);
    at += 2;
    for (int i = 0; i < 2; ++i) frame(at + i) = static_cast<S>(s.last_action[i]);
    frame.array() *= frame_scale_.array();
    auto hist = history_.col(e);
    if (new_episode) {
      for (Index k = 0; k < H; ++k) hist.segment(k * F, F) = frame;
    } else {
      for (Index k = H - 1; k > 0; --k) hist.segment(k * F, F) = hist.segment((k - 1) * F, F);
      hist.head(F) = frame;
    }
    const S hs = static_cast<S>(L_.config.height_scale);
    auto actor = out.actor_obs.col(e);
    auto critic = out.critic_obs.col(e);
    actor.head(L_.history_size) = hist;
    critic.head(F) = frame;
    const Index v = L_.critic_velocity_offset;
    const S lv = static_cast<S>(L_.config.lin_vel_scale);
    critic(v) = lv * static_cast<S>(s.d[0] / c_.kp);
    critic(v + 1) = lv * static_cast<S>(s.d[1] / c_.kp);
    critic(v + 2) = S(0);
    if (L_.config.critic_disturbance) {
      const double dm = c_.disturbance > 0.0 ? c_.disturbance : 1.0;
      critic(v + 3) = static_cast<S>(s.d[0] / dm);
      critic(v + 4) = static_cast<S>(s.d[1] / dm);
      critic(v + 5) = S(0);
    }
    for (Index i = 0; i < n_h; ++i) {
      const double h = (i % c_.n_contexts == s.context ? 1.0 : -1.0) * c_.height_step;
      critic(L_.critic_heights_offset + i) = hs * static_cast<S>(h);
      actor(L_.heights_offset + i) = hs * static_cast<S>(h + c_.height_noise * rng.normal());
    }
  }

  ContextReachConfig c_;
  ObservationLayout L_;
  std::vector<Env> envs_;
  Matrix<S> history_;  ///< (history_size x n_envs)
  Vector<S> frame_scale_;
  Vector<S> frame_;  ///< scratch for one frame
};

/// A checked ContextReach.
template <class S>
Result<ContextReach<S>> make_context_reach(const ContextReachConfig& c) {
  if (Status s = validate(c); !s) return s.error();
  return ContextReach<S>(c);
}

}  // namespace cmoe
