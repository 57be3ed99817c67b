// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/rl/rollout_storage.hpp"

#include <doctest/doctest.h>

using namespace cmoe;

TEST_CASE("rollout storage records steps step-major and bootstraps time-outs") {
  const EnvSpec spec{3, 4, 5, 2};
  RolloutStorage<double> st = make_rollout_storage<double>(spec, 2);
  CHECK(st.size() == 6);
  EnvBuffers<double> env = make_env_buffers<double>(spec);
  for (Index t = 0; t < 2; ++t) {
    Matrix<double> obs = Matrix<double>::Constant(4, 3, double(t)), critic(5, 3), a(2, 3), mu(2, 3);
    critic.setConstant(10.0 + t);
    a.setConstant(-1.0 - t);
    mu.setZero();
    Matrix<double> std(2, 1), v(1, 3), lp(1, 3);
    std << 0.5, 0.7;
    v << 1, 2, 3;
    lp << -1, -2, -3;
    record_action<double>(st, obs, critic, a, mu, std, v, lp);
    env.reward << 0.1, 0.2, 0.3;
    env.next_critic_obs.setConstant(100.0 + t);
    env.terminated = {0, 1, 0};
    env.truncated = {0, 0, static_cast<std::uint8_t>(t == 1)};
    record_outcome(st, env, 0.9);
  }
  CHECK(st.full());
  // step 1, env 2 (column 5) timed out: r = 0.3 + 0.9 * V = 0.3 + 2.7
  CHECK(st.rewards(0, 5) == doctest::Approx(3.0));
  CHECK(st.rewards(0, 2) == doctest::Approx(0.3));  // step 0, env 2: no time-out
  CHECK(st.dones(0, 1) == 1.0);                     // terminated
  CHECK(st.timeouts(0, 1) == 0.0);
  CHECK(st.dones(0, 5) == 1.0);
  CHECK(st.timeouts(0, 5) == 1.0);
  CHECK(st.dones(0, 3) == 0.0);
  CHECK(st.actor_obs(0, 4) == 1.0);  // column t N + e
  CHECK(st.next_critic_obs(0, 4) == 101.0);
  CHECK(st.action_std(1, 4) == 0.7);  // the shared std, broadcast
  st.clear();
  CHECK(st.step == 0);
}
