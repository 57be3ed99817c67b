// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/moe/gate.hpp"
#include "cmoe/nn/parameters.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("gate weights are a distribution and its backward equals finite differences") {
  Rng rng(4);
  Gate<double> g(6, {8}, 4);
  for (auto& l : g.net.layers) init_default(l, rng);
  Matrix<double> x(6, 5), w(4, 5);
  fill_normal(rng, x, 0.0, 2.0);
  fill_normal(rng, w);
  auto ws = make_workspace(g, 5);
  const Matrix<double> p = forward(g, ws, x);
  for (Index j = 0; j < 5; ++j) {
    CHECK(std::abs(p.col(j).sum() - 1.0) < 1e-12);
    CHECK(p.col(j).minCoeff() > 0.0);
  }
  auto loss = [&] { return (forward(g, ws, x).array() * w.array()).sum(); };
  forward(g, ws, x);
  GateGrad<double> grad(g);
  backward(g, ws, w, grad);
  auto P = tensors(g);
  auto G = tensors(grad);
  REQUIRE(P.size() == 4);
  CHECK(P[0].name == "0.weight");
  CHECK(P[2].name == "2.weight");
  for (std::size_t i = 0; i < P.size(); ++i) {
    INFO("parameter " << P[i].name);
    CHECK(rel_error(G[i].flat(), numeric_gradient(loss, P[i].data, P[i].size())) <= 1e-6);
  }
}
