// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/rl/runner.hpp"

#include "cmoe/rl/context_reach.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace cmoe;

// The fast version of bench/bench_ppo's learning curve: PPO with the CMoE network on
// ContextReach with the default PpoConfig. The untrained policy earns about 0.1 reward per step.
// Within 40 iterations of 64 environments the mean reward of the last 5 iterations must exceed
// the first iteration's by 0.12 and be at least twice it (bench_ppo shows the whole curve).
TEST_CASE("PPO with the CMoE network learns ContextReach") {
  ContextReachConfig ec;
  ec.n_envs = 64;
  ContextReach<float> env(ec);
  Rng rng(1);
  ActorCritic<float> model = make_actor_critic<float>(context_reach_policy(PolicyVariant::CMoE, ec), rng);
  OnPolicyRunner<float> runner(model, env, official_ppo_config());
  const int iterations = 40;
  double first = 0, last = 0;
  for (int i = 0; i < iterations; ++i) {
    const IterationStats it = runner.iterate(rng);
    REQUIRE(it.update.status.ok());
    if (i == 0) first = it.mean_reward;
    if (i >= iterations - 5) last += it.mean_reward / 5.0;
    CHECK(std::isfinite(it.update.total_loss));
  }
  MESSAGE("mean reward per step: first iteration " << first << ", last five " << last);
  CHECK(last >= first + 0.12);
  CHECK(last >= 2.0 * first);
}
