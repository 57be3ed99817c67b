// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/policy/actor_critic.hpp"

#include "../support/finite_diff.hpp"
#include "../support/network_fixture.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

namespace {

template <class S>
void check_forward(const ActorCritic<S>& m, const Json& c, double tol) {
  const Matrix<S> obs = as_batch<S>(c["actor_obs"]);
  const Matrix<S> critic = as_batch<S>(c["critic_obs"]);
  auto ws = make_workspace(m, obs.cols());
  const Matrix<S> mean = act(m, ws, obs);
  CHECK(rel_error(mean, as_batch<S>(c["mean"])) <= tol);
  CHECK(rel_error(gate_weights(ws), as_batch<S>(c["gate_weights"])) <= tol);
  const Matrix<S> value = evaluate(m, ws, critic);
  CHECK(rel_error(value, as_batch<S>(c["value"])) <= tol);
  CHECK(rel_error(ws.state.mu.leftCols(obs.cols()), as_batch<S>(c["state_mu"])) <= tol);
  CHECK(rel_error(ws.state.velocity.leftCols(obs.cols()), as_batch<S>(c["state_velocity"])) <= tol);
  if (m.config.has_terrain_estimator())
    CHECK(rel_error(ws.terrain.latent.leftCols(obs.cols()), as_batch<S>(c["terrain_latent"])) <=
          tol);
}

}  // namespace

TEST_CASE("small networks: forward and every gradient match the PyTorch twin (float)") {
  for (const char* variant : {"cmoe", "vanilla_moe", "base"}) {
    INFO("variant " << variant);
    const Json& c = golden("network.json")["small"][variant];
    const ActorCritic<float> m = fixture_model(c["config"]);
    check_forward(m, c, 1e-5);

    const Matrix<float> obs = as_batch<float>(c["actor_obs"]);
    auto ws = make_workspace(m, obs.cols());
    act(m, ws, obs);
    evaluate(m, ws, as_batch<float>(c["critic_obs"]));
    ActorCriticGrad<float> g(m);
    actor_backward(m, ws, as_batch<float>(c["d_mean"]), g);
    critic_backward(m, ws, as_batch<float>(c["d_value"]), g);
    check_grads(g, c["grads"], 1e-4);
  }
}

TEST_CASE("official-size networks match the PyTorch twin (float)") {
  for (const char* variant : {"cmoe", "vanilla_moe", "base"}) {
    INFO("variant " << variant);
    ActorCritic<float> m(official_config(variant == std::string("cmoe") ? PolicyVariant::CMoE
                                         : variant == std::string("vanilla_moe")
                                             ? PolicyVariant::VanillaMoE
                                             : PolicyVariant::Base));
    fill_hashed(m);
    check_forward(m, golden("network.json")["official"][variant], 1e-5);
  }
}

TEST_CASE("a checkpoint exported from PyTorch loads and reproduces the twin") {
  const ActorCritic<float> m = golden_model_file("exported_small_cmoe.json");
  CHECK(m.config.variant == PolicyVariant::CMoE);
  CHECK(m.n_experts() == 3);
  check_forward(m, golden("network.json")["exported"], 1e-5);
}

TEST_CASE("actor-critic gradients equal finite differences for every parameter (double)") {
  for (PolicyVariant v : {PolicyVariant::CMoE, PolicyVariant::VanillaMoE, PolicyVariant::Base}) {
    INFO("variant " << std::string(to_string(v)));
    ActorCriticConfig c = official_config(v);
    c.observation.n_actions = 2;
    c.observation.history = 2;
    c.observation.height_rows = 2;
    c.observation.height_cols = 2;
    c.state_estimator = {30, {6}, 3, 3, {5}, 15, Activation::ELU};
    c.terrain_estimator = {4, {5}, 2, {4}, Activation::ELU};
    c.n_experts = v == PolicyVariant::Base ? 1 : 3;
    c.gate_hidden = {5};
    c.actor_hidden = {6};
    c.critic_hidden = {5};
    c.gate_projector_hidden = {4};
    c.terrain_projector_hidden = {4};
    c.n_embedding = 3;
    c.n_prototypes = 4;
    REQUIRE_MESSAGE(validate(c).ok(), validate(c).message());
    Rng rng(8);
    ActorCritic<double> m = make_actor_critic<double>(c, rng);
    const ObservationLayout L = m.layout();
    const Index B = 3;
    Matrix<double> obs(L.actor_size, B), critic(L.critic_size, B), dmu(2, B), dv(1, B);
    fill_normal(rng, obs);
    fill_normal(rng, critic);
    fill_normal(rng, dmu);
    fill_normal(rng, dv);
    auto ws = make_workspace(m, B);
    // the value mixes with the gate weights held constant, as in the authors' code
    Matrix<double> w_fixed;
    auto objective = [&] {
      const double a = (act(m, ws, obs).array() * dmu.array()).sum();
      auto cws = make_workspace(m.critics, B);
      return a + (forward(m.critics, cws, critic, w_fixed).array() * dv.array()).sum();
    };
    act(m, ws, obs);
    w_fixed = gate_weights(ws);
    evaluate(m, ws, critic);
    ActorCriticGrad<double> g(m);
    actor_backward(m, ws, dmu, g);
    critic_backward(m, ws, dv, g);
    auto P = tensors(m);
    auto G = tensors(g);
    REQUIRE(same_layout(P, G));
    for (std::size_t i = 0; i < P.size(); ++i) {
      INFO("parameter " << P[i].name);
      if (P[i].name.rfind("state_estimator.", 0) == 0 ||
          P[i].name.rfind("terrain_estimator.", 0) == 0) {
        // the estimators' outputs are constants to the policy: no gradient reaches them
        CHECK(G[i].flat().isZero());
        continue;
      }
      CHECK(rel_error(G[i].flat(), numeric_gradient(objective, P[i].data, P[i].size()), 1e-12) <=
            1e-6);
    }
  }
}

TEST_CASE("parameter counts: official CMoE and the baselines of the same size") {
  const ActorCritic<float> cmoe(official_config(PolicyVariant::CMoE));
  const ActorCritic<float> base(official_config(PolicyVariant::Base));
  const ActorCritic<float> vanilla(official_config(PolicyVariant::VanillaMoE));
  // the whole CMoE state_dict (reference: about 2.57 M; the PyTorch twin counts the same)
  CHECK(parameter_count(cmoe) == 2566571);
  CHECK(parameter_count(vanilla) == 2449374);
  // actor side: 5 experts x 246,668 + gate 20,869; critic side: 5 x 230,401
  Index moe_actor = parameter_count(cmoe.gate), moe_critic = 0, base_actor = 0, base_critic = 0;
  for (const auto& e : cmoe.actors.experts) moe_actor += parameter_count(e);
  for (const auto& e : cmoe.critics.experts) moe_critic += parameter_count(e);
  CHECK(moe_actor == 5 * 246668 + 20869);
  CHECK(moe_critic == 5 * 230401);
  base_actor = parameter_count(base.actors.experts[0]);
  base_critic = parameter_count(base.critics.experts[0]);
  CHECK(std::abs(double(base_actor) / moe_actor - 1.0) < 0.02);
  CHECK(std::abs(double(base_critic) / moe_critic - 1.0) < 0.02);
  CHECK(cmoe.n_policy_input() == 157);
  CHECK(vanilla.n_policy_input() == 141);
  CHECK(tensors(cmoe).front().name == "state_estimator.encoder.0.weight");
  // Base: state estimator (20 tensors), terrain estimator (18), then rsl_rl's actor / critic / std
  const auto bt = tensors(base);
  CHECK(bt[38].name == "actor.0.weight");
  CHECK(bt[46].name == "critic.0.weight");
  CHECK(bt.back().name == "std");
  CHECK(bt.size() == 55);
}

TEST_CASE("batch 1 equals the batched columns, float and double agree, ablation drops an expert") {
  Rng rng(9);
  const ActorCritic<double> md = make_actor_critic<double>(official_config(), rng);
  ActorCritic<float> mf(md.config);
  {
    auto src = tensors(md);
    auto dst = tensors(mf);
    for (std::size_t i = 0; i < src.size(); ++i) dst[i].flat() = src[i].flat().cast<float>();
  }
  Matrix<double> obs(527, 4);
  fill_normal(rng, obs);
  auto wsd = make_workspace(md, 4, WorkspaceKind::Inference);
  auto wsf = make_workspace(mf, 4, WorkspaceKind::Inference);
  const Matrix<double> yd = act(md, wsd, obs);
  const Matrix<float> yf = act(mf, wsf, obs.cast<float>());
  CHECK(rel_error(yf, yd) <= 1e-5);
  const Matrix<float> wf = gate_weights(wsf);
  for (Index j = 0; j < 4; ++j) {
    const Vector<float> o = obs.col(j).cast<float>();
    const Vector<float> y1 = act(mf, wsf, o);
    CHECK(rel_error(y1, yf.col(j)) <= 1e-5);
    CHECK(rel_error(gate_weights(wsf), wf.col(j)) <= 1e-5);
  }
  // dropping expert 2 equals mixing the other four with their own weights
  act(md, wsd, obs);
  const Matrix<double> w = gate_weights(wsd);
  Matrix<double> ref = Matrix<double>::Zero(12, 4);
  for (Index i = 0; i < 5; ++i) {
    if (i == 2) continue;
    const Matrix<double> f = output(wsd.actors.experts[static_cast<std::size_t>(i)]);
    for (Index j = 0; j < 4; ++j) ref.col(j) += w(i, j) * f.col(j);
  }
  const Matrix<double> ablated = act(md, wsd, obs, ExpertAblation{2, false});
  CHECK(rel_error(ablated, ref) <= 1e-12);
}

TEST_CASE("config validation names what does not fit") {
  ActorCriticConfig c = official_config();
  c.state_estimator.n_input = 440;
  const Status s = validate(c);
  REQUIRE_FALSE(s.ok());
  CHECK(s.error().path == "state_estimator/n_input");
  CHECK(s.error().expected == "450");
  c = official_config(PolicyVariant::Base);
  c.n_experts = 5;
  CHECK(validate(c).error().path == "n_experts");
  c = official_config();
  c.terrain_estimator.n_input = 70;
  CHECK(validate(c).error().path == "terrain_estimator/n_input");
  c = official_config();
  c.init_std = 0.0;
  CHECK(validate(c).error().path == "init_std");
}
