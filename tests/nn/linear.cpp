// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/linear.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("Linear matches torch.nn.Linear forward and backward (float)") {
  const Json& g = golden("nn.json")["linear"];
  Linear<float> m;
  m.W = as_matrix<float>(g["W"]);
  m.b = as_vector<float>(g["b"]);
  const Matrix<float> x = as_batch<float>(g["x"]);
  const Matrix<float> dy = as_batch<float>(g["dy"]);
  Matrix<float> y(m.n_out(), x.cols());
  forward(m, x, y);
  CHECK(rel_error(y, as_batch<float>(g["y"])) <= 1e-5);

  LinearGrad<float> grad(m);
  Matrix<float> dx(m.n_in(), x.cols());
  backward(m, x, dy, grad, dx);
  CHECK(rel_error(grad.dW, as_matrix<float>(g["dW"])) <= 1e-5);
  CHECK(rel_error(grad.db, as_vector<float>(g["db"])) <= 1e-5);
  CHECK(rel_error(dx, as_batch<float>(g["dx"])) <= 1e-5);

  // gradients accumulate
  backward(m, x, dy, grad);
  CHECK(rel_error(grad.dW, 2.0f * as_matrix<float>(g["dW"])) <= 1e-5);
}

TEST_CASE("Linear backward equals central finite differences (double)") {
  Rng rng(3);
  Linear<double> m(6, 4);
  init_default(m, rng);
  Matrix<double> x(6, 3), w(4, 3);
  fill_normal(rng, x);
  fill_normal(rng, w);
  auto loss = [&] {
    Matrix<double> y(4, 3);
    forward(m, x, y);
    return (y.array() * w.array()).sum();
  };
  LinearGrad<double> grad(m);
  Matrix<double> dx(6, 3);
  backward(m, x, w, grad, dx);
  CHECK(rel_error(grad.dW, numeric_gradient(loss, m.W)) <= 1e-7);
  CHECK(rel_error(grad.db, numeric_gradient(loss, m.b)) <= 1e-7);
  CHECK(rel_error(dx, numeric_gradient(loss, x)) <= 1e-7);
}

TEST_CASE("Linear batch-1 path equals the batched path") {
  Rng rng(4);
  Linear<float> m(33, 17);
  init_default(m, rng);
  Matrix<float> x(33, 5);
  fill_normal(rng, x);
  Matrix<float> y(17, 5);
  forward(m, x, y);
  for (Index j = 0; j < 5; ++j) {
    Vector<float> yj(17);
    forward(m, x.col(j), yj);
    CHECK(rel_error(yj, y.col(j)) <= 1e-6);
  }
}

TEST_CASE("init_default draws U(-1/sqrt(n_in), 1/sqrt(n_in)) like PyTorch") {
  Rng rng(5);
  Linear<double> m(400, 300);
  init_default(m, rng);
  const double k = 1.0 / std::sqrt(400.0);
  CHECK(m.W.cwiseAbs().maxCoeff() <= k);
  CHECK(m.b.cwiseAbs().maxCoeff() <= k);
  // U(-k, k): mean 0, variance k^2/3 (120000 draws: sd of the mean ~ 1.7e-4 k)
  CHECK(std::abs(m.W.mean()) < 1e-3 * k);
  const double var = m.W.array().square().mean();
  CHECK(std::abs(var - k * k / 3.0) < 0.02 * k * k / 3.0);
  CHECK(m.W.cwiseAbs().maxCoeff() > 0.99 * k);
}
