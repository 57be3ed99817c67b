// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/rl/cmoe_ppo.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/network_fixture.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <tuple>

using namespace cmoe;
using namespace cmoe::test;

namespace {

template <class S>
RolloutStorage<S> storage_from(const ActorCritic<S>& m, const Json& c) {
  const ObservationLayout L = m.layout();
  const EnvSpec spec{c["n_envs"].get<Index>(), L.actor_size, L.critic_size, m.n_actions()};
  RolloutStorage<S> st = make_rollout_storage<S>(spec, c["n_steps"].get<Index>());
  const Json& d = c["data"];
  st.actor_obs = as_batch<S>(d["obs"]);
  st.critic_obs = as_batch<S>(d["critic"]);
  st.next_critic_obs = as_batch<S>(d["next_critic"]);
  st.actions = as_batch<S>(d["actions"]);
  st.action_mean = as_batch<S>(d["old_mu"]);
  st.action_std = as_batch<S>(d["old_sigma"]);
  st.log_probs = as_batch<S>(d["old_logp"]);
  st.values = as_batch<S>(d["old_values"]);
  st.returns = as_batch<S>(d["returns"]);
  st.advantages = as_batch<S>(d["advantages"]);
  if (d.contains("expert")) st.expert_actions = as_batch<S>(d["expert"]);
  st.step = st.n_steps;
  return st;
}

PpoConfig config_from(const Json& c) {
  const Json& p = c["ppo"];
  PpoConfig o;
  o.n_steps = c["n_steps"];
  o.n_epochs = p["n_epochs"];
  o.n_minibatches = p["n_minibatches"];
  o.clip = p["clip"];
  o.learning_rate = p["learning_rate"];
  o.desired_kl = p["desired_kl"];
  o.value_coef = p["value_coef"];
  o.entropy_coef = p["entropy_coef"];
  o.max_grad_norm = p["max_grad_norm"];
  o.kld_weight = p["kld_weight"];
  o.imitation_coef = p.value("imitation_coef", 0.0);
  o.sample_policy_latent = true;
  return o;
}

template <class S>
struct FixtureNoise {
  std::map<std::tuple<int, Index, Index>, Matrix<S>> eps;
  explicit FixtureNoise(const Json& list) {
    for (const auto& e : list) {
      const std::string kind = e["kind"];
      const int k = kind == "policy" ? 0 : (kind == "state" ? 1 : 2);
      eps[{k, e["epoch"].get<Index>(), e["minibatch"].get<Index>()}] = as_batch<S>(e["eps"]);
    }
  }
  LatentNoiseSource<S> source() const {
    return [this](LatentDraw d, Index epoch, Index k, MatrixRef<S> out) {
      out = eps.at({static_cast<int>(d), epoch, k});
    };
  }
};

double mean_of(const Json& records, const char* key) {
  double s = 0;
  for (const auto& r : records) s += r[key].get<double>();
  return s / static_cast<double>(records.size());
}

template <class S>
double worst_parameter_error(const ActorCritic<S>& m, const Json& ref) {
  double worst = 0;
  int compared = 0;
  for (const auto& t : tensors(const_cast<ActorCritic<S>&>(m))) {
    auto it = ref.find(t.name);
    REQUIRE_MESSAGE(it != ref.end(), "the twin has no " << t.name);
    const double e = t.rank == 1 ? rel_error(t.flat(), as_vector<double>(*it))
                                 : rel_error(t.matrix(), as_matrix<double>(*it));
    INFO("parameter " << t.name);
    CHECK(std::isfinite(e));
    worst = std::max(worst, e);
    ++compared;
  }
  CHECK(compared == static_cast<int>(ref.size()));
  return worst;
}

/// Runs a fixture case's update on `m` (its storage, config, permutation and noise).
template <class S>
PpoUpdateStats run_fixture_update(ActorCritic<S>& m, const Json& c) {
  const RolloutStorage<S> st = storage_from(m, c);
  auto ppo = make_cmoe_ppo(m, config_from(c), c["n_envs"].get<Index>());
  REQUIRE(ppo.ok());
  const FixtureNoise<S> noise(c["noise"]);
  return ppo.value().update(m, st, c["permutation"].get<std::vector<Index>>(), noise.source());
}

}  // namespace

TEST_CASE("one CMoE PPO update equals the PyTorch twin's, every variant (double)") {
  for (const char* variant : {"cmoe", "vanilla_moe", "base"}) {
    INFO("variant " << std::string(variant));
    const Json& c = golden("ppo.json")["update"][variant];
    ActorCritic<double> m = fixture_model_double(c["config"]);
    const PpoUpdateStats s = run_fixture_update(m, c);
    REQUIRE(s.status.ok());
    CHECK(s.n_steps == 4);
    CHECK(s.n_skipped == 0);
    const Json& rec = c["records"];
    CHECK(s.learning_rate == doctest::Approx(rec.back()["lr"].get<double>()).epsilon(1e-12));
    CHECK(s.surrogate_loss == doctest::Approx(mean_of(rec, "surrogate")).epsilon(1e-9));
    CHECK(s.value_loss == doctest::Approx(mean_of(rec, "value")).epsilon(1e-9));
    CHECK(s.entropy == doctest::Approx(mean_of(rec, "entropy")).epsilon(1e-9));
    CHECK(s.contrastive_loss == doctest::Approx(mean_of(rec, "contrastive")).epsilon(1e-9));
    CHECK(s.state_estimator_loss == doctest::Approx(mean_of(rec, "state_estimator")).epsilon(1e-9));
    CHECK(s.terrain_estimator_loss ==
          doctest::Approx(mean_of(rec, "terrain_estimator")).epsilon(1e-9));
    CHECK(s.kl_mean == doctest::Approx(mean_of(rec, "kl_mean")).epsilon(1e-9));
    CHECK(s.grad_norm == doctest::Approx(mean_of(rec, "grad_norm")).epsilon(1e-9));
    CHECK(s.total_loss == doctest::Approx(mean_of(rec, "total")).epsilon(1e-9));
    const double err = worst_parameter_error(m, c["parameters"]);
    MESSAGE(std::string(variant) << ": worst parameter error after the update (double) " << err);
    CHECK(err <= 1e-10);
  }
}

TEST_CASE("an update with the imitation loss equals the PyTorch twin's (double)") {
  for (const char* variant : {"cmoe", "base"}) {
    INFO("variant " << std::string(variant));
    const Json& c = golden("ppo.json")["update_imitation"][variant];
    REQUIRE(config_from(c).imitation_coef == 0.5);
    ActorCritic<double> m = fixture_model_double(c["config"]);
    const PpoUpdateStats s = run_fixture_update(m, c);
    REQUIRE(s.status.ok());
    const Json& rec = c["records"];
    CHECK(mean_of(rec, "imitation") > 0.1);
    CHECK(s.imitation_loss == doctest::Approx(mean_of(rec, "imitation")).epsilon(1e-9));
    CHECK(s.surrogate_loss == doctest::Approx(mean_of(rec, "surrogate")).epsilon(1e-9));
    CHECK(s.grad_norm == doctest::Approx(mean_of(rec, "grad_norm")).epsilon(1e-9));
    CHECK(s.total_loss == doctest::Approx(mean_of(rec, "total")).epsilon(1e-9));
    CHECK(worst_parameter_error(m, c["parameters"]) <= 1e-10);
  }
  // without the labels the update refuses, naming them, and moves nothing
  const Json& c = golden("ppo.json")["update_imitation"]["base"];
  ActorCritic<double> m = fixture_model_double(c["config"]);
  RolloutStorage<double> st = storage_from(m, c);
  st.expert_actions.resize(0, 0);
  auto ppo = make_cmoe_ppo(m, config_from(c), c["n_envs"].get<Index>());
  REQUIRE(ppo.ok());
  const Matrix<double> before = m.std;
  Rng rng(1);
  const PpoUpdateStats s = ppo.value().update(m, st, rng);
  CHECK_FALSE(s.status.ok());
  CHECK(s.status.message().find("expert_actions") != std::string::npos);
  CHECK(m.std == before);
}

TEST_CASE("one CMoE PPO update equals the PyTorch twin's within 1e-4 in float") {
  const Json& c = golden("ppo.json")["update"]["cmoe"];
  ActorCritic<float> m = fixture_model(c["config"]);
  const PpoUpdateStats s = run_fixture_update(m, c);
  REQUIRE(s.status.ok());
  const double err = worst_parameter_error(m, c["parameters"]);
  MESSAGE("cmoe: worst parameter error after the update (float) " << err);
  CHECK(err <= 1e-4);
}

TEST_CASE("the update only moves what it should") {
  const Json& c = golden("ppo.json")["update"]["cmoe"];
  ActorCritic<double> m = fixture_model_double(c["config"]);
  const ActorCritic<double> before = m;
  const RolloutStorage<double> st = storage_from(m, c);
  PpoConfig cfg = config_from(c);
  CmoePpo<double> ppo(m, cfg, st.size());
  const FixtureNoise<double> noise(c["noise"]);
  ppo.update(m, st, c["permutation"].get<std::vector<Index>>(), noise.source());
  auto now = tensors(m);
  auto old = tensors(const_cast<ActorCritic<double>&>(before));
  for (std::size_t i = 0; i < now.size(); ++i) {
    INFO("parameter " << now[i].name);
    const bool moved = !(now[i].flat() - old[i].flat()).isZero(0.0);
    const bool dead = now[i].name.rfind("experts.", 0) == 0 &&
                      now[i].name.find(".std") != std::string::npos;
    // the estimators' fc_var of the terrain AE is unused by its loss
    const bool unused = now[i].name.rfind("terrain_estimator.fc_var", 0) == 0;
    CHECK(moved == !(dead || unused));
  }
  // the estimators' optimisers stepped once per minibatch, the main one too
  CHECK(ppo.optimizer().step_count() == 4);
  CHECK(ppo.state_estimator_optimizer().step_count() == 4);
  CHECK(ppo.terrain_estimator_optimizer().step_count() == 4);
  // learn_std off: the std stays, the rest moves as before
  ActorCritic<double> m2 = before;
  cfg.learn_std = false;
  CmoePpo<double> ppo2(m2, cfg, st.size());
  ppo2.update(m2, st, c["permutation"].get<std::vector<Index>>(), noise.source());
  CHECK(m2.std == before.std);
  CHECK(m.std != before.std);
  auto now2 = tensors(m2);
  for (std::size_t i = 0; i < now2.size(); ++i)
    if (now2[i].name.rfind("actors.", 0) == 0) {
      INFO("parameter " << now2[i].name);
      CHECK_FALSE((now2[i].flat() - old[i].flat()).isZero(0.0));
    }
}

TEST_CASE("a value warm-up moves the critics alone and lowers the value loss") {
  for (const char* variant : {"cmoe", "base"}) {
    INFO("variant " << std::string(variant));
    const Json& c = golden("ppo.json")["update"][variant];
    ActorCritic<double> m = fixture_model_double(c["config"]);
    const ActorCritic<double> before = m;
    const RolloutStorage<double> st = storage_from(m, c);
    PpoConfig cfg = config_from(c);
    cfg.train_policy = false;
    cfg.clipped_value_loss = false;  // (the clipped loss holds the values within the clip of the stored ones)
    CmoePpo<double> ppo(m, cfg, st.size());
    const FixtureNoise<double> noise(c["noise"]);
    const auto perm = c["permutation"].get<std::vector<Index>>();
    const PpoUpdateStats first = ppo.update(m, st, perm, noise.source());
    REQUIRE(first.status.ok());
    auto now = tensors(m);
    auto old = tensors(const_cast<ActorCritic<double>&>(before));
    int critics = 0;
    for (std::size_t i = 0; i < now.size(); ++i) {
      INFO("parameter " << now[i].name);
      const bool critic = now[i].name.rfind("critic.", 0) == 0 || now[i].name.find(".critic.") != std::string::npos;
      const bool moved = !(now[i].flat() - old[i].flat()).isZero(0.0);
      CHECK(moved == critic);
      critics += critic ? 1 : 0;
    }
    CHECK(critics >= 2);
    CHECK(ppo.optimizer().step_count() == 0);
    CHECK(ppo.critic_optimizer().step_count() == cfg.n_epochs * cfg.n_minibatches);
    CHECK(ppo.state_estimator_optimizer().step_count() == 0);
    CHECK(ppo.learning_rate() == cfg.learning_rate);  // the KL adapts nothing
    // the same returns again and again: the critics fit them
    PpoUpdateStats last = first;
    for (int u = 0; u < 30; ++u) last = ppo.update(m, st, perm, noise.source());
    CHECK(last.value_loss < 0.5 * first.value_loss);
    // and training the policy again moves the rest
    ppo.set_train_policy(true);
    const ActorCritic<double> warmed = m;
    ppo.update(m, st, perm, noise.source());
    CHECK(ppo.optimizer().step_count() == cfg.n_epochs * cfg.n_minibatches);
    CHECK(m.std != warmed.std);
  }
}

TEST_CASE("an update drawn from an Rng is reproducible and reports per-expert gate weights") {
  const Json& c = golden("ppo.json")["update"]["cmoe"];
  ActorCritic<float> a = fixture_model(c["config"]);
  ActorCritic<float> b = a;
  const RolloutStorage<float> st = storage_from(a, c);
  CmoePpo<float> pa(a, config_from(c), st.size()), pb(b, config_from(c), st.size());
  Rng ra(5), rb(5);
  const PpoUpdateStats sa = pa.update(a, st, ra);
  pb.update(b, st, rb);
  auto ta = tensors(a);
  auto tb = tensors(b);
  for (std::size_t i = 0; i < ta.size(); ++i) CHECK(ta[i].flat() == tb[i].flat());
  REQUIRE(sa.gate_weight_mean.size() == 3);
  double sum = 0;
  for (double w : sa.gate_weight_mean) {
    CHECK(w > 0.0);
    sum += w;
  }
  CHECK(sum == doctest::Approx(1.0).epsilon(1e-5));
  CHECK(sa.clip_fraction >= 0.0);
  CHECK(sa.clip_fraction <= 1.0);
}

TEST_CASE("non-finite rollout data skips steps instead of poisoning the parameters") {
  const Json& c = golden("ppo.json")["update"]["cmoe"];
  ActorCritic<float> m = fixture_model(c["config"]);
  RolloutStorage<float> st = storage_from(m, c);
  st.advantages(0, 3) = std::numeric_limits<float>::quiet_NaN();
  st.actor_obs(0, 7) = std::numeric_limits<float>::infinity();
  CmoePpo<float> ppo(m, config_from(c), st.size());
  Rng rng(1);
  const PpoUpdateStats s = ppo.update(m, st, rng);
  CHECK_FALSE(s.status.ok());
  CHECK(s.n_skipped >= 1);
  for (const auto& t : tensors(m)) {
    INFO("parameter " << t.name);
    CHECK(t.flat().allFinite());
  }
}

TEST_CASE("make_cmoe_ppo rejects what cannot work") {
  const Json& c = golden("ppo.json")["update"]["base"];
  ActorCritic<float> m = fixture_model(c["config"]);
  PpoConfig cfg = config_from(c);
  cfg.n_minibatches = 1000;
  auto r = make_cmoe_ppo(m, cfg, 4);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message().find("n_minibatches") != std::string::npos);
  cfg = config_from(c);
  cfg.learning_rate = -1;
  CHECK_FALSE(make_cmoe_ppo(m, cfg, 4).ok());
  CHECK_FALSE(make_cmoe_ppo(m, config_from(c), 0).ok());
  EnvSpec spec{4, m.layout().actor_size + 1, m.layout().critic_size, m.n_actions()};
  const Status s = validate_env_for(m, spec);
  REQUIRE_FALSE(s.ok());
  CHECK(s.error().message().find("n_actor_obs") != std::string::npos);
}

TEST_CASE("update refuses a storage, model or permutation it was not made for") {
  const Json& c = golden("ppo.json")["update"]["cmoe"];
  ActorCritic<float> m = fixture_model(c["config"]);
  RolloutStorage<float> st = storage_from(m, c);
  CmoePpo<float> ppo(m, config_from(c), st.size());
  Rng rng(1);
  const ActorCritic<float> before = m;
  auto unchanged = [&] {
    auto a = tensors(m);
    auto b = tensors(const_cast<ActorCritic<float>&>(before));
    for (std::size_t i = 0; i < a.size(); ++i)
      if (a[i].flat() != b[i].flat()) return false;
    return true;
  };
  {
    RolloutStorage<float> half = st;
    half.step = 2;  // not full
    const PpoUpdateStats s = ppo.update(m, half, rng);
    REQUIRE_FALSE(s.status.ok());
    CHECK(s.status.error().message().find("storage/step") != std::string::npos);
  }
  {
    const Json& b = golden("ppo.json")["update"]["vanilla_moe"];
    ActorCritic<float> other = fixture_model(b["config"]);
    const PpoUpdateStats s = ppo.update(other, st, rng);
    CHECK_FALSE(s.status.ok());
  }
  {
    std::vector<Index> perm(static_cast<std::size_t>(st.size()), 0);  // repeated index
    const FixtureNoise<float> noise(c["noise"]);
    const PpoUpdateStats s = ppo.update(m, st, perm, noise.source());
    REQUIRE_FALSE(s.status.ok());
    CHECK(s.status.error().message().find("permutation") != std::string::npos);
  }
  {
    CmoePpo<float> empty;
    CHECK_FALSE(empty.update(m, st, rng).status.ok());
  }
  CHECK(unchanged());
}

// ---- DAgger's aggregation: the replay buffer and its imitation steps ----

TEST_CASE("imitation_loss_gradient equals central finite differences of coef mse(mu, label)") {
  for (const char* variant : {"cmoe", "base"}) {
    INFO("variant " << std::string(variant));
    const Json& c = golden("ppo.json")["update_imitation"][variant];
    ActorCritic<double> m = fixture_model_double(c["config"]);
    const RolloutStorage<double> st = storage_from(m, c);
    const Index B = 5;
    const Matrix<double> obs = st.actor_obs.leftCols(B), labels = st.expert_actions.leftCols(B);
    auto ws = make_workspace(m, B, WorkspaceKind::Training);
    ActorCriticGrad<double> g(m);
    set_zero(g);
    Matrix<double> d_mu;
    const double coef = 0.7;
    const double loss = imitation_loss_gradient(m, ws, obs, labels, coef, g, d_mu);
    CHECK(loss > 0.0);
    auto w = make_workspace(m, B, WorkspaceKind::Inference);
    const std::function<double()> loss_at = [&] {
      const Matrix<double> mu = act(m, w, obs);
      return coef * (mu - labels).squaredNorm() / static_cast<double>(mu.size());
    };
    CHECK(loss == doctest::Approx(loss_at()).epsilon(1e-12));
    auto params = tensors(m);
    auto grads = tensors(g);
    REQUIRE(params.size() == grads.size());
    int checked = 0;
    for (std::size_t t = 0; t < params.size(); ++t) {
      INFO("parameter " << params[t].name);
      const std::string& n = params[t].name;
      const bool policy = n.rfind("actor.", 0) == 0 || n.rfind("gating_network.", 0) == 0 ||
                          (n.rfind("experts.", 0) == 0 && n.find(".actor.") != std::string::npos);
      if (!policy) {
        // the estimators' outputs are constants; critics, std and the contrastive head get nothing
        CHECK(grads[t].flat().isZero(0.0));
        continue;
      }
      auto p = params[t].flat();
      const Index n_el = p.size();
      for (Index k = 0; k < n_el; k += std::max<Index>(1, n_el / 7)) {
        // a step of 1e-5: O(h^2) truncation, about 1e-16 loss / h of rounding
        const double fd = numeric_gradient(loss_at, &p(k), 1, 1e-5)(0);
        CHECK(std::abs(grads[t].flat()(k) - fd) <= 1e-9 + 1e-5 * std::abs(fd));
        ++checked;
      }
    }
    CHECK(checked > 20);
  }
}

TEST_CASE("the replay buffer keeps the newest samples, oldest first, and leaves out non-finite ones") {
  const Json& c = golden("ppo.json")["update_imitation"]["cmoe"];
  ActorCritic<double> m = fixture_model_double(c["config"]);
  RolloutStorage<double> st = storage_from(m, c);
  const Index N = st.size();
  PpoConfig cfg = config_from(c);
  cfg.imitation_replay = N + N / 2;
  cfg.imitation_replay_steps = 3;
  CmoePpo<double> ppo(m, cfg, N);
  Rng rng(2);
  const PpoUpdateStats s1 = ppo.update(m, st, rng);
  REQUIRE(s1.status.ok());
  CHECK(s1.replay_samples == N);
  CHECK(s1.replay_steps == 3);
  CHECK(s1.replay_loss > 0.0);
  CHECK(ppo.replay_observations() == st.actor_obs);
  CHECK(ppo.replay_labels() == st.expert_actions);
  // a second rollout wraps the ring round: the last N / 2 of the first, then all of the second
  RolloutStorage<double> st2 = st;
  st2.actor_obs.array() += 1.0;
  st2.expert_actions.array() *= 0.5;
  const PpoUpdateStats s2 = ppo.update(m, st2, rng);
  CHECK(s2.replay_samples == N + N / 2);
  const Matrix<double> o = ppo.replay_observations(), l = ppo.replay_labels();
  REQUIRE(o.cols() == N + N / 2);
  CHECK(o.leftCols(N / 2) == st.actor_obs.rightCols(N / 2));
  CHECK(o.rightCols(N) == st2.actor_obs);
  CHECK(l.leftCols(N / 2) == st.expert_actions.rightCols(N / 2));
  CHECK(l.rightCols(N) == st2.expert_actions);
  CHECK(ppo.replay_optimizer().step_count() == 6);
  // a sample whose label or observation is not finite stays out of the buffer
  CmoePpo<double> ppo3(m, cfg, N);
  RolloutStorage<double> st3 = st;
  st3.expert_actions(st3.expert_actions.rows() - 1, 4) = std::numeric_limits<double>::quiet_NaN();
  st3.actor_obs(0, 9) = std::numeric_limits<double>::infinity();
  ppo3.update(m, st3, rng);
  CHECK(ppo3.replay_size() == N - 2);
  CHECK(ppo3.replay_observations().allFinite());
  CHECK(ppo3.replay_labels().allFinite());
}

TEST_CASE("the replay steps fit the labels better than the update alone, and only with a buffer") {
  const Json& c = golden("ppo.json")["update_imitation"]["base"];
  const ActorCritic<double> start = fixture_model_double(c["config"]);
  const RolloutStorage<double> st = storage_from(start, c);
  const Index N = st.size();
  auto fit = [&](Index steps) {
    ActorCritic<double> m = start;
    PpoConfig cfg = config_from(c);
    cfg.schedule = LrSchedule::Fixed;
    cfg.imitation_replay = steps > 0 ? 4 * N : 0;
    cfg.imitation_replay_steps = steps;
    CmoePpo<double> ppo(m, cfg, N);
    Rng rng(3);
    PpoUpdateStats s;
    for (int k = 0; k < 10; ++k) s = ppo.update(m, st, rng);
    REQUIRE(s.status.ok());
    CHECK(s.replay_steps == steps);
    auto ws = make_workspace(m, N, WorkspaceKind::Inference);
    const Matrix<double> mu = act(m, ws, st.actor_obs);
    return (mu - st.expert_actions).squaredNorm() / static_cast<double>(mu.size());
  };
  auto ws0 = make_workspace(start, N, WorkspaceKind::Inference);
  const double before = (act(start, ws0, st.actor_obs) - st.expert_actions).squaredNorm() /
                        static_cast<double>(st.expert_actions.size());
  const double plain = fit(0), replayed = fit(20);
  MESSAGE("mse(mu, label): before " << before << ", 10 updates " << plain << ", with 20 replay steps each "
                                    << replayed);
  CHECK(replayed < 0.5 * plain);
  CHECK(replayed < 0.5 * before);
  // validate() refuses what cannot work
  PpoConfig bad = config_from(c);
  bad.imitation_replay_steps = 5;
  CHECK_FALSE(validate(bad).ok());
  bad.imitation_replay = -1;
  CHECK_FALSE(validate(bad).ok());
  bad.imitation_replay = 100;
  bad.imitation_replay_steps = -1;
  CHECK_FALSE(validate(bad).ok());
  bad.imitation_replay_steps = 5;
  CHECK(validate(bad).ok());
}
