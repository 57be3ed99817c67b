// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/moe/mixture.hpp"
#include "cmoe/nn/parameters.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

namespace {
MixtureOfExperts<double> make_mixture(Rng& rng, Index n, Index in, Index out) {
  MixtureOfExperts<double> m;
  for (Index i = 0; i < n; ++i)
    m.experts.push_back(make_mlp<double>({in, 7, out}, Activation::ELU, rng));
  return m;
}
}  // namespace

TEST_CASE("mixture forward is the weighted sum of the experts") {
  Rng rng(1);
  const auto m = make_mixture(rng, 3, 5, 2);
  Matrix<double> x(5, 4), w(3, 4);
  fill_normal(rng, x);
  fill_uniform(rng, w, 0.0, 1.0);
  auto ws = make_workspace(m, 4);
  const Matrix<double> y = forward(m, ws, x, w);
  Matrix<double> ref = Matrix<double>::Zero(2, 4);
  for (Index i = 0; i < 3; ++i) {
    auto e = make_workspace(m.experts[static_cast<std::size_t>(i)], 4);
    const Matrix<double> f = forward(m.experts[static_cast<std::size_t>(i)], e, x);
    for (Index j = 0; j < 4; ++j) ref.col(j) += w(i, j) * f.col(j);
  }
  CHECK(rel_error(y, ref) <= 1e-14);
}

TEST_CASE("mixture backward equals finite differences for expert parameters and weights") {
  Rng rng(2);
  auto m = make_mixture(rng, 3, 5, 2);
  Matrix<double> x(5, 4), w(3, 4), dy(2, 4);
  fill_normal(rng, x);
  fill_uniform(rng, w, 0.0, 1.0);
  fill_normal(rng, dy);
  auto ws = make_workspace(m, 4);
  auto loss = [&] { return (forward(m, ws, x, w).array() * dy.array()).sum(); };
  forward(m, ws, x, w);
  MixtureOfExpertsGrad<double> g(m);
  Matrix<double> dw(3, 4);
  backward(m, ws, dy, g, dw);
  CHECK(rel_error(dw, numeric_gradient(loss, w)) <= 1e-7);
  auto P = tensors(m);
  auto G = tensors(g);
  REQUIRE(same_layout(P, G));
  for (std::size_t i = 0; i < P.size(); ++i) {
    INFO("parameter " << P[i].name);
    CHECK(rel_error(G[i].flat(), numeric_gradient(loss, P[i].data, P[i].size())) <= 1e-6);
  }
}

TEST_CASE("expert ablation: drop one expert, with and without renormalising") {
  Rng rng(3);
  const auto m = make_mixture(rng, 3, 4, 2);
  Matrix<double> x(4, 2);
  fill_normal(rng, x);
  Matrix<double> w(3, 2);
  w << 0.5, 0.2,  //
      0.3, 0.8,   //
      0.2, 0.0;
  auto ws = make_workspace(m, 2);
  std::vector<Matrix<double>> f;
  for (std::size_t i = 0; i < 3; ++i) {
    auto e = make_workspace(m.experts[i], 2);
    f.push_back(forward(m.experts[i], e, x));
  }
  // drop expert 1: the others keep their weights (column 0: 0.5 f0 + 0.2 f2)
  const Matrix<double> kept = forward(m, ws, x, w, ExpertAblation{1, false});
  CHECK(rel_error(kept.col(0), Vector<double>(0.5 * f[0].col(0) + 0.2 * f[2].col(0))) <= 1e-14);
  CHECK(rel_error(kept.col(1), Vector<double>(0.2 * f[0].col(1))) <= 1e-14);
  CHECK(ws.weights.col(0).sum() == doctest::Approx(0.7));
  // renormalised: weights divided by 1 - w_1 (column 0: 0.5/0.7 f0 + 0.2/0.7 f2)
  const Matrix<double> renorm = forward(m, ws, x, w, ExpertAblation{1, true});
  CHECK(rel_error(renorm.col(0), Vector<double>((0.5 * f[0].col(0) + 0.2 * f[2].col(0)) / 0.7)) <=
        1e-14);
  CHECK(rel_error(renorm.col(1), f[0].col(1)) <= 1e-14);
  for (Index j = 0; j < 2; ++j) CHECK(ws.weights.col(j).sum() == doctest::Approx(1.0));
  // an expert holding all the weight: the others share it equally
  Matrix<double> all(3, 1);
  all << 0.0, 1.0, 0.0;
  forward(m, ws, x.col(0), all, ExpertAblation{1, true});
  CHECK(ws.weights(0, 0) == doctest::Approx(0.5));
  CHECK(ws.weights(1, 0) == 0.0);
  // no ablation leaves the weights alone
  forward(m, ws, x, w);
  CHECK(ws.weights.leftCols(2) == w);
}
