// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/estimators/terrain_estimator.hpp"

#include "../support/finite_diff.hpp"
#include "../support/network_fixture.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("terrain estimator latent and L_AE with gradients match the PyTorch twin (float)") {
  for (const char* variant : {"cmoe", "base"}) {
    INFO("variant " << variant);
    const Json& c = golden("network.json")["small"][variant];
    const ActorCritic<float> ac = fixture_model(c["config"]);
    const TerrainEstimator<float>& te = ac.terrain_estimator;
    const Matrix<float> obs = as_batch<float>(c["actor_obs"]);
    const Matrix<float> h = obs.bottomRows(te.n_input());
    auto ws = make_workspace(te, h.cols());
    encode(te, ws, h);
    CHECK(rel_error(ws.latent.leftCols(h.cols()), as_batch<float>(c["terrain_latent"])) <= 1e-5);

    TerrainEstimatorGrad<float> g(te);
    const double loss = terrain_estimator_loss<float>(te, ws, h, h, &g);
    CHECK(loss == doctest::Approx(c["ae"]["loss"].get<double>()).epsilon(1e-5));
    Json grads = Json::object();
    for (auto it = c["ae"]["grads"].begin(); it != c["ae"]["grads"].end(); ++it)
      grads[it.key().substr(std::string("terrain_estimator.").size())] = it.value();
    check_grads(g, grads, 1e-4);
    CHECK(g.fc_var.dW.isZero());  // the authors' unused head
  }
}

TEST_CASE("L_AE backward equals finite differences, input and ground-truth targets (double)") {
  TerrainEstimatorConfig c;
  c.n_input = 10;
  c.encoder_hidden = {8, 6};
  c.n_latent = 3;
  c.decoder_hidden = {7};
  Rng rng(5);
  TerrainEstimator<double> te = make_terrain_estimator<double>(c, rng);
  Matrix<double> h(10, 3), truth(10, 3);
  fill_normal(rng, h);
  fill_normal(rng, truth);
  auto ws = make_workspace(te, 3);
  for (const Matrix<double>* target : {&h, &truth}) {
    auto loss = [&] { return terrain_estimator_loss<double>(te, ws, h, *target, nullptr); };
    TerrainEstimatorGrad<double> g(te);
    terrain_estimator_loss<double>(te, ws, h, *target, &g);
    auto P = tensors(te);
    auto G = tensors(g);
    for (std::size_t i = 0; i < P.size(); ++i) {
      INFO("parameter " << P[i].name);
      CHECK(rel_error(G[i].flat(), numeric_gradient(loss, P[i].data, P[i].size()), 1e-12) <= 1e-6);
    }
  }
}
