// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/estimators/state_estimator.hpp"

#include "../support/finite_diff.hpp"
#include "../support/network_fixture.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("state estimator outputs and L_CS with gradients match the PyTorch twin (float)") {
  for (const char* variant : {"cmoe", "vanilla_moe", "base"}) {
    INFO("variant " << variant);
    const Json& c = golden("network.json")["small"][variant];
    const ActorCritic<float> ac = fixture_model(c["config"]);
    const StateEstimator<float>& se = ac.state_estimator;
    const ObservationLayout L = ac.layout();
    const Matrix<float> obs = as_batch<float>(c["actor_obs"]);
    const Matrix<float> critic = as_batch<float>(c["critic_obs"]);
    const Matrix<float> next_critic = as_batch<float>(c["next_critic_obs"]);
    const Index B = obs.cols();
    auto ws = make_workspace(se, B);
    encode(se, ws, obs.topRows(L.history_size));
    CHECK(rel_error(ws.mu.leftCols(B), as_batch<float>(c["state_mu"])) <= 1e-5);
    CHECK(rel_error(ws.log_var.leftCols(B), as_batch<float>(c["state_log_var"])) <= 1e-5);
    CHECK(rel_error(ws.velocity.leftCols(B), as_batch<float>(c["state_velocity"])) <= 1e-5);

    const Json& v = c["vae"];
    StateEstimatorGrad<float> g(se);
    const StateEstimatorLoss loss = state_estimator_loss<float>(
        se, ws, obs.topRows(L.history_size), critic.middleRows(L.critic_velocity_offset, 3),
        next_critic.middleRows(L.next_target_offset, L.next_target_size), as_batch<float>(v["eps"]),
        v["beta"].get<double>(), &g);
    CHECK(loss.total == doctest::Approx(v["total"].get<double>()).epsilon(1e-5));
    CHECK(loss.velocity == doctest::Approx(v["velocity"].get<double>()).epsilon(1e-5));
    CHECK(loss.reconstruction == doctest::Approx(v["reconstruction"].get<double>()).epsilon(1e-5));
    CHECK(loss.kld == doctest::Approx(v["kld"].get<double>()).epsilon(1e-5));
    // the fixture names tensors from the actor-critic's root
    Json grads = Json::object();
    for (auto it = v["grads"].begin(); it != v["grads"].end(); ++it)
      grads[it.key().substr(std::string("state_estimator.").size())] = it.value();
    check_grads(g, grads, 1e-4);
  }
}

TEST_CASE("L_CS backward equals finite differences for every parameter (double)") {
  StateEstimatorConfig c;
  c.n_input = 12;
  c.encoder_hidden = {9, 7};
  c.n_latent = 3;
  c.n_velocity = 3;
  c.decoder_hidden = {5};
  c.n_target = 8;
  for (ReparamNoise noise : {ReparamNoise::Gaussian, ReparamNoise::Uniform}) {
    INFO("noise " << (noise == ReparamNoise::Gaussian ? "gaussian" : "uniform"));
    Rng rng(21);
    StateEstimator<double> se = make_state_estimator<double>(c, rng);
    const Index B = 4;
    Matrix<double> hist(12, B), vt(3, B), nt(8, B), eps(3, B);
    fill_normal(rng, hist);
    fill_normal(rng, vt);
    fill_normal(rng, nt);
    draw_reparam_noise<double>(rng, noise, eps);
    auto ws = make_workspace(se, B);
    const double beta = 0.3;  // large enough that the KL gradient matters
    auto loss = [&] {
      return state_estimator_loss<double>(se, ws, hist, vt, nt, eps, beta, nullptr).total;
    };
    StateEstimatorGrad<double> g(se);
    state_estimator_loss<double>(se, ws, hist, vt, nt, eps, beta, &g);
    auto P = tensors(se);
    auto G = tensors(g);
    REQUIRE(same_layout(P, G));
    for (std::size_t i = 0; i < P.size(); ++i) {
      INFO("parameter " << P[i].name);
      CHECK(rel_error(G[i].flat(), numeric_gradient(loss, P[i].data, P[i].size())) <= 1e-6);
    }
  }
}

TEST_CASE("reparameterisation noise: Gaussian moments and uniform on the unit interval") {
  Rng rng(3);
  Matrix<double> e(16, 4000);
  draw_reparam_noise<double>(rng, ReparamNoise::Gaussian, e);
  CHECK(std::abs(e.mean()) < 0.01);
  CHECK(std::abs(e.array().square().mean() - 1.0) < 0.02);
  draw_reparam_noise<double>(rng, ReparamNoise::Uniform, e);
  CHECK(e.minCoeff() >= 0.0);
  CHECK(e.maxCoeff() < 1.0);
  CHECK(std::abs(e.mean() - 0.5) < 0.01);
}

TEST_CASE("state estimator config: authors' defaults, names and validation") {
  const StateEstimatorConfig c;
  REQUIRE(validate(c).ok());
  StateEstimator<float> se(c);
  CHECK(se.config() == c);
  const auto t = tensors(se);
  CHECK(t.front().name == "encoder.0.weight");
  CHECK(t[4].name == "encoder.4.weight");
  CHECK(t[6].name == "fc_mu.weight");
  CHECK(t[8].name == "fc_var.weight");
  CHECK(t[10].name == "fc_explicit.weight");
  CHECK(t.back().name == "decoder.6.bias");
  CHECK(t[12].cols == 19);  // decoder input [z (16), v (3)]
  StateEstimatorConfig bad = c;
  bad.encoder_hidden.clear();
  CHECK_FALSE(validate(bad).ok());
}
