// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/rl/runner.hpp"

#include "cmoe/rl/context_reach.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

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

// Imitation on ContextReach, whose expert gives the action with the target as its PD
// equilibrium: with imitation_coef 1 and a quarter of the environments acting on the expert's
// labels, 15 iterations bring mse(mu, label) down by a fifth at least,
// the driven samples carry no advantage, and the reward per step rises 0.1 above PPO's alone.
TEST_CASE("imitation learns the expert's actions, its driven samples out of the surrogate") {
  auto run = [](double coef, double share, double& imitation_first, double& imitation_last) {
    ContextReachConfig ec;
    ec.n_envs = 32;
    ContextReach<float> env(ec);
    Rng rng(2);
    ActorCritic<float> model = make_actor_critic<float>(context_reach_policy(PolicyVariant::Base, ec), rng);
    PpoConfig pc = official_ppo_config();
    pc.imitation_coef = coef;
    auto runner = make_on_policy_runner(model, env, pc);
    REQUIRE(runner.ok());
    REQUIRE(runner.value().set_expert_share(share).ok());
    double reward = 0;
    for (int i = 0; i < 15; ++i) {
      const IterationStats it = runner.value().iterate(rng);
      REQUIRE(it.update.status.ok());
      if (i == 0) imitation_first = it.update.imitation_loss;
      imitation_last = it.update.imitation_loss;
      if (i >= 10) reward += it.mean_reward / 5.0;
    }
    const RolloutStorage<float>& st = runner.value().storage();
    const Index driven = static_cast<Index>(std::lround(share * 32));
    for (Index t = 0; t < st.n_steps; ++t) {
      if (driven > 0) CHECK(st.advantages.middleCols(st.column(t), driven).cwiseAbs().maxCoeff() == 0.0f);
      if (driven < 32) CHECK(st.advantages.middleCols(st.column(t) + driven, 32 - driven).cwiseAbs().maxCoeff() > 0.0f);
    }
    CHECK(st.log_probs.allFinite());
    return reward;
  };
  double f0 = 0, l0 = 0, f1 = 0, l1 = 0;
  const double ppo = run(0.0, 0.0, f0, l0);
  const double imitated = run(1.0, 0.25, f1, l1);
  MESSAGE("reward per step over iterations 11-15: PPO " << ppo << ", with imitation " << imitated
                                                        << "; mse(mu, label) " << f1 << " -> " << l1);
  CHECK(f0 == 0.0);  // (no imitation, no loss)
  CHECK(l1 < 0.8 * f1);
  CHECK(imitated > ppo + 0.1);
  // the runner refuses weights and shares out of range
  ContextReach<float> env;
  Rng rng(1);
  ActorCritic<float> model = make_actor_critic<float>(context_reach_policy(PolicyVariant::Base, {}), rng);
  auto runner = make_on_policy_runner(model, env, official_ppo_config());
  REQUIRE(runner.ok());
  CHECK_FALSE(runner.value().set_imitation_coef(-1.0).ok());
  CHECK_FALSE(runner.value().set_imitation_coef(std::nan("")).ok());
  CHECK_FALSE(runner.value().set_expert_share(1.5).ok());
  CHECK(runner.value().set_expert_share(1.0).ok());
}

namespace {
// ContextReach, keeping the actions each step applied
struct RecordingReach final : VecEnv<float> {
  explicit RecordingReach(const ContextReachConfig& c) : env(c) {}
  EnvSpec spec() const override { return env.spec(); }
  void reset(Rng& rng, EnvBuffers<float>& out) override { env.reset(rng, out); }
  void step(const ConstMatrixRef<float>& actions, Rng& rng, EnvBuffers<float>& out) override {
    applied.emplace_back(actions);
    env.step(actions, rng, out);
  }
  bool has_expert() const override { return env.has_expert(); }
  bool expert_actions(MatrixRef<float> out) override { return env.expert_actions(out); }
  bool supports_observed_actions() const override { return true; }
  bool set_observed_actions(const ConstMatrixRef<float>& observed) override {
    observed_at.push_back(static_cast<Index>(applied.size()));  // (the step it is for)
    this->observed.emplace_back(observed);
    return true;
  }
  ContextReach<float> env;
  std::vector<Matrix<float>> applied, observed;
  std::vector<Index> observed_at;
};
}  // namespace

// What each environment acts on, from the stored sample a, mean mu and label l of every step:
// an environment share f: a + (l - mu) in the first round(f N) environments, a in the others;
// an action share f: a + f (l - mu) in all of them. The expert's samples carry no advantage.
TEST_CASE("an expert share acts on the labels per environment or mixed into every action") {
  struct Case {
    ExpertMix mix;
    double share;
  };
  for (const Case c : {Case{ExpertMix::Environments, 0.25}, Case{ExpertMix::Actions, 0.3}, Case{ExpertMix::Actions, 0.0}}) {
    CAPTURE(to_string(c.mix));
    CAPTURE(c.share);
    ContextReachConfig ec;
    ec.n_envs = 16;
    RecordingReach env(ec);
    Rng rng(4);
    ActorCritic<float> model = make_actor_critic<float>(context_reach_policy(PolicyVariant::Base, ec), rng);
    PpoConfig pc = official_ppo_config();
    pc.imitation_coef = 1.0;  // (the storage keeps the labels)
    auto runner = make_on_policy_runner(model, env, pc);
    REQUIRE(runner.ok());
    REQUIRE(runner.value().set_expert_share(c.share, c.mix).ok());
    CHECK(runner.value().expert_mix() == c.mix);
    CHECK(runner.value().expert_share() == c.share);
    REQUIRE(runner.value().iterate(rng).update.status.ok());
    const RolloutStorage<float>& st = runner.value().storage();
    REQUIRE(static_cast<Index>(env.applied.size()) == st.n_steps);
    const Index N = 16, driven = c.mix == ExpertMix::Environments ? 4 : (c.share > 0 ? N : 0);
    double largest_pull = 0;
    for (Index t = 0; t < st.n_steps; ++t) {
      const auto a = st.actions.middleCols(st.column(t), N);
      const auto mu = st.action_mean.middleCols(st.column(t), N);
      const auto l = st.expert_actions.middleCols(st.column(t), N);
      for (Index e = 0; e < N; ++e) {
        const double f = e < driven ? (c.mix == ExpertMix::Actions ? c.share : 1.0) : 0.0;
        const Vector<float> want = (a.col(e).cast<double>() + f * (l.col(e) - mu.col(e)).cast<double>()).cast<float>();
        CHECK((env.applied[static_cast<std::size_t>(t)].col(e) - want).cwiseAbs().maxCoeff() <= 1e-5f);
        largest_pull = std::max(largest_pull, f * static_cast<double>((l.col(e) - mu.col(e)).cwiseAbs().maxCoeff()));
        if (e < driven) CHECK(st.advantages(0, st.column(t) + e) == 0.0f);
        else CHECK(st.advantages(0, st.column(t) + e) != 0.0f);
      }
    }
    if (c.share > 0) CHECK(largest_pull > 0.01);  // (the labels do move the actions)
  }
}

// ExpertObserved::Policy: at every step the expert takes part in, the environment is told to
// show the policy's own sample (the stored action) while it executes the mixed one; not at
// all without an expert share; refused by an environment that cannot.
TEST_CASE("the learner's own actions observed where the expert takes part in acting") {
  for (const double share : {0.4, 0.0}) {
    CAPTURE(share);
    ContextReachConfig ec;
    ec.n_envs = 8;
    RecordingReach env(ec);
    Rng rng(6);
    ActorCritic<float> model = make_actor_critic<float>(context_reach_policy(PolicyVariant::Base, ec), rng);
    PpoConfig pc = official_ppo_config();
    pc.imitation_coef = 1.0;
    auto runner = make_on_policy_runner(model, env, pc);
    REQUIRE(runner.ok());
    REQUIRE(runner.value().set_expert_share(share, ExpertMix::Actions).ok());
    REQUIRE(runner.value().set_expert_observed(ExpertObserved::Policy).ok());
    CHECK(runner.value().expert_observed() == ExpertObserved::Policy);
    REQUIRE(runner.value().iterate(rng).update.status.ok());
    const RolloutStorage<float>& st = runner.value().storage();
    if (share == 0.0) {
      CHECK(env.observed.empty());
      continue;
    }
    REQUIRE(static_cast<Index>(env.observed.size()) == st.n_steps);
    double pulled = 0;
    for (Index t = 0; t < st.n_steps; ++t) {
      const auto k = static_cast<std::size_t>(t);
      CHECK(env.observed_at[k] == t);
      CHECK((env.observed[k] - st.actions.middleCols(st.column(t), 8)).cwiseAbs().maxCoeff() == 0.0f);
      pulled = std::max(pulled, static_cast<double>((env.applied[k] - env.observed[k]).cwiseAbs().maxCoeff()));
    }
    CHECK(pulled > 0.01);  // (what is executed is not what is shown)
  }
  ContextReach<float> plain;
  Rng rng(1);
  ActorCritic<float> model = make_actor_critic<float>(context_reach_policy(PolicyVariant::Base, {}), rng);
  auto runner = make_on_policy_runner(model, plain, official_ppo_config());
  REQUIRE(runner.ok());
  CHECK_FALSE(runner.value().set_expert_observed(ExpertObserved::Policy).ok());
  CHECK(runner.value().set_expert_observed(ExpertObserved::Executed).ok());
}
