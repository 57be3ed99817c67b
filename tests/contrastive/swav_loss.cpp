// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/contrastive/swav_loss.hpp"

#include "../support/finite_diff.hpp"
#include "../support/network_fixture.hpp"

#include <doctest/doctest.h>

#include <limits>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("the contrastive loss and its gradients match the authors' function (float)") {
  for (const char* label : {"authors", "per_sample"}) {
    INFO("reduction " << label);
    const Json& c = golden("contrastive.json")["loss"][label];
    ActorCritic<float> m = fixture_model(c["config"]);
    normalize_prototypes(m.contrastive);
    CHECK(rel_error(m.contrastive.prototypes, as_matrix<float>(c["normalized_prototypes"])) <=
          1e-6);
    const Matrix<float> obs = as_batch<float>(c["actor_obs"]);
    auto ws = make_workspace(m, obs.cols());
    ContrastiveOptions o;
    o.reduction = std::string(label) == "authors" ? SwavReduction::MeanOverSamplesAndPrototypes
                                                  : SwavReduction::MeanOverSamples;
    ActorCriticGrad<float> g(m);
    const ContrastiveLoss L = contrastive_loss(m, ws, obs, o, &g);
    REQUIRE(L.status.ok());
    CHECK(L.loss == doctest::Approx(c["loss"].get<double>()).epsilon(1e-5));
    CHECK(rel_error(ws.contrastive.d_gate.leftCols(obs.cols()), as_batch<float>(c["d_gate"])) <=
          1e-4);
    // the gate's parameters receive dL/dw through their own gate pass
    check_grads(g, c["grads"], 1e-4);
  }
}

TEST_CASE("contrastive loss gradients equal finite differences (double)") {
  Rng rng(12);
  ContrastiveHead<double> h(4, 7, {6}, {5}, 3, 6);
  init_default(h, rng);
  normalize_prototypes(h);
  const Index B = 5;
  Matrix<double> w(4, B), t(7, B);
  fill_uniform(rng, w, 0.0, 1.0);
  fill_normal(rng, t);
  auto ws = make_workspace(h, B);
  for (bool train_protos : {true, false}) {
    ContrastiveOptions o;
    o.train_prototypes = train_protos;
    ContrastiveHeadGrad<double> g(h);
    contrastive_loss<double>(h, ws, w, t, o, &g);
    const Matrix<double> d_gate = ws.d_gate.leftCols(B);
    // Sinkhorn's q is a constant of the loss: hold it fixed while differentiating numerically
    const Matrix<double> qg = ws.q_g.leftCols(B), qe = ws.q_e.leftCols(B);
    auto fixed_q_loss = [&] {
      auto wl = make_workspace(h, B);
      contrastive_loss<double>(h, wl, w, t, o, nullptr);
      const double c = 0.5 / (double(B) * h.n_prototypes());
      return -c * ((qg.array() * wl.logp_e.leftCols(B).array()).sum() +
                   (qe.array() * wl.logp_g.leftCols(B).array()).sum());
    };
    auto P = tensors(h);
    auto G = tensors(g);
    for (std::size_t i = 0; i < P.size(); ++i) {
      INFO("parameter " << P[i].name << (train_protos ? "" : " (prototypes frozen)"));
      if (!train_protos && P[i].name == "prototypes.weight") {
        CHECK(G[i].flat().isZero());
        continue;
      }
      CHECK(rel_error(G[i].flat(), numeric_gradient(fixed_q_loss, P[i].data, P[i].size())) <= 1e-6);
    }
    CHECK(rel_error(d_gate, numeric_gradient(fixed_q_loss, w)) <= 1e-6);
  }
}

TEST_CASE("contrastive loss: degenerate and non-finite inputs") {
  Rng rng(13);
  ContrastiveHead<float> h(5, 9, {8}, {8}, 4, 3);
  init_default(h, rng);
  normalize_prototypes(h);
  Matrix<float> w(5, 1), t(9, 1);
  fill_uniform(rng, w, 0.0, 1.0);
  fill_normal(rng, t);
  auto ws = make_workspace(h, 1);
  ContrastiveOptions o;
  ContrastiveHeadGrad<float> g(h);
  // a batch of one sample is defined
  const ContrastiveLoss one = contrastive_loss<float>(h, ws, w, t, o, &g);
  CHECK(one.status.ok());
  CHECK(std::isfinite(one.loss));
  // NaN in the gate weights: an error naming it, NaN loss, no gradient
  set_zero(g);
  w(2, 0) = std::numeric_limits<float>::quiet_NaN();
  const ContrastiveLoss bad = contrastive_loss<float>(h, ws, w, t, o, &g);
  CHECK_FALSE(bad.status.ok());
  CHECK(bad.status.error().path == "gate_weights");
  CHECK(std::isnan(bad.loss));
  CHECK(g.prototypes.isZero());
  w(2, 0) = 0.1f;
  t(0, 0) = std::numeric_limits<float>::infinity();
  CHECK(contrastive_loss<float>(h, ws, w, t, o, &g).status.error().path == "terrain_input");
  // one prototype: every assignment is 1 and log_softmax is 0, so the loss is 0
  ContrastiveHead<float> k1(5, 9, {8}, {8}, 4, 1);
  init_default(k1, rng);
  normalize_prototypes(k1);
  auto ws1 = make_workspace(k1, 1);
  t(0, 0) = 0.3f;
  CHECK(contrastive_loss<float>(k1, ws1, w, t, o, nullptr).loss == 0.0);
  // bad options are refused
  ContrastiveOptions bo;
  bo.temperature = -0.2;
  CHECK(validate(bo).error().path == "temperature");
  CHECK(prototypes_trainable(313, 313));
  CHECK_FALSE(prototypes_trainable(312, 313));
}
