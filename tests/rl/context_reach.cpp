// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/rl/context_reach.hpp"

#include "cmoe/rl/cmoe_ppo.hpp"
#include "cmoe/rl/runner.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>

using namespace cmoe;

TEST_CASE("ContextReach fits the networks made for it, every variant") {
  ContextReachConfig c;
  c.n_envs = 5;
  ContextReach<float> env(c);
  for (PolicyVariant v : {PolicyVariant::CMoE, PolicyVariant::VanillaMoE, PolicyVariant::Base}) {
    INFO(std::string(to_string(v)));
    const ActorCriticConfig p = context_reach_policy(v, c);
    REQUIRE(validate(p).ok());
    ActorCritic<float> m(p);
    CHECK(validate_env_for(m, env.spec()).ok());
  }
}

TEST_CASE("ContextReach episodes: time limit, termination, pre-reset next observation") {
  ContextReachConfig c;
  c.n_envs = 2;
  c.episode_length = 5;
  c.random_start_step = false;
  ContextReach<double> env(c);
  const ObservationLayout& L = env.layout();
  EnvBuffers<double> b = make_env_buffers<double>(env.spec());
  Rng rng(4);
  env.reset(rng, b);
  // a fresh episode fills the whole history with its first frame
  CHECK(b.actor_obs.col(0).head(L.frame_size) ==
        b.actor_obs.col(0).segment(L.frame_size, L.frame_size));
  Matrix<double> a = Matrix<double>::Zero(2, 2);
  a(0, 1) = 1e6;  // env 1 is driven far out: clipped to 100, it leaves q_limit and terminates
  int terminated = 0, truncated = 0;
  for (int t = 0; t < 5; ++t) {
    const Matrix<double> frame_before = b.actor_obs.topRows(L.frame_size);
    env.step(a, rng, b);
    if (b.terminated[1]) {
      ++terminated;
      // the next critic observation is the terminal state's (q beyond the limit), the actor's
      // is the new episode's
      const Index q0 = ObservationLayout::offset_of(L.frame, "dof_pos");
      CHECK(std::abs(b.next_critic_obs(q0, 1)) > c.q_limit);
      CHECK(std::abs(b.critic_obs(q0, 1)) <= c.init_q);
    }
    if (b.truncated[0]) ++truncated;
    if (!b.done(0)) {
      // the history shifts by one frame, newest first
      CHECK(b.actor_obs.col(0).segment(L.frame_size, L.frame_size) == frame_before.col(0));
    }
    CHECK(b.terminated[0] == 0);
  }
  CHECK(truncated == 1);  // after exactly episode_length steps
  CHECK(terminated >= 1);
  CHECK(b.truncated[1] == 0);
}

TEST_CASE("ContextReach: the context is in the heights, the target follows it") {
  ContextReachConfig c;
  c.n_envs = 64;
  c.height_noise = 0.0;
  ContextReach<double> env(c);
  const ObservationLayout& L = env.layout();
  EnvBuffers<double> b = make_env_buffers<double>(env.spec());
  Rng rng(9);
  env.reset(rng, b);
  int seen[4] = {0, 0, 0, 0};
  for (Index e = 0; e < c.n_envs; ++e) {
    const Index k = env.context(e);
    ++seen[k];
    for (Index i = 0; i < L.n_heights; ++i) {
      const double h = b.actor_obs(L.heights_offset + i, e);
      CHECK(h == doctest::Approx((i % 4 == k ? 1.0 : -1.0) * 0.1 * L.config.height_scale));
    }
  }
  for (int k = 0; k < 4; ++k) CHECK(seen[k] > 0);
}

TEST_CASE("ContextReach is deterministic for a seed and survives non-finite actions") {
  ContextReachConfig c;
  c.n_envs = 3;
  ContextReach<float> e1(c), e2(c);
  EnvBuffers<float> b1 = make_env_buffers<float>(e1.spec()), b2 = make_env_buffers<float>(e2.spec());
  Rng r1(2), r2(2);
  e1.reset(r1, b1);
  e2.reset(r2, b2);
  Matrix<float> a = Matrix<float>::Constant(2, 3, 0.3f);
  a(1, 2) = std::numeric_limits<float>::quiet_NaN();
  for (int t = 0; t < 30; ++t) {
    e1.step(a, r1, b1);
    e2.step(a, r2, b2);
  }
  CHECK(b1.actor_obs == b2.actor_obs);
  CHECK(b1.reward == b2.reward);
  CHECK(b1.actor_obs.allFinite());
  CHECK(b1.reward.allFinite());
}

TEST_CASE("ContextReachConfig validation") {
  CHECK(validate(ContextReachConfig{}).ok());
  ContextReachConfig c;
  c.dt = 0;
  CHECK_FALSE(validate(c).ok());
  c = {};
  c.n_contexts = 0;
  CHECK_FALSE(validate(c).ok());
  c = {};
  c.height_noise = std::numeric_limits<double>::infinity();
  CHECK_FALSE(validate(c).ok());
}

TEST_CASE("checked construction of the task and the runner") {
  ContextReachConfig c;
  c.n_envs = 0;
  auto bad = make_context_reach<float>(c);
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().message().find("n_envs") != std::string::npos);
  c.n_envs = 4;
  auto env = make_context_reach<float>(c);
  REQUIRE(env.ok());
  Rng rng(3);
  ActorCriticConfig pc = context_reach_policy(PolicyVariant::VanillaMoE, c);
  ActorCritic<float> m = make_actor_critic<float>(pc, rng);
  CHECK(make_on_policy_runner(m, env.value(), official_ppo_config()).ok());
  PpoConfig ppo;
  ppo.n_minibatches = 0;
  CHECK_FALSE(make_on_policy_runner(m, env.value(), ppo).ok());
  // a model of another task does not fit
  ActorCritic<float> other(official_config(PolicyVariant::VanillaMoE));
  auto r = make_on_policy_runner(other, env.value(), official_ppo_config());
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message().find("n_actor_obs") != std::string::npos);
}
