// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/softmax.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("softmax and log_softmax match PyTorch, large logits included (float)") {
  const Json& g = golden("nn.json")["softmax"];
  const Matrix<float> x = as_batch<float>(g["x"]);
  Matrix<float> y(x.rows(), x.cols()), dx(x.rows(), x.cols());

  softmax<float>(x, y);
  CHECK(y.allFinite());
  CHECK(rel_error(y, as_batch<float>(g["softmax"]["y"])) <= 1e-5);
  softmax_backward<float>(y, as_batch<float>(g["softmax"]["dy"]), dx);
  CHECK(rel_error(dx, as_batch<float>(g["softmax"]["dx"])) <= 1e-5);

  log_softmax<float>(x, y);
  CHECK(y.allFinite());
  CHECK(rel_error(y, as_batch<float>(g["log_softmax"]["y"])) <= 1e-5);
  log_softmax_backward<float>(y, as_batch<float>(g["log_softmax"]["dy"]), dx);
  CHECK(rel_error(dx, as_batch<float>(g["log_softmax"]["dx"])) <= 1e-5);
}

TEST_CASE("softmax columns sum to one and work in place") {
  Rng rng(2);
  Matrix<double> x(5, 7);
  fill_normal(rng, x, 0.0, 30.0);
  Matrix<double> y(5, 7);
  softmax<double>(x, y);
  for (Index j = 0; j < 7; ++j) CHECK(std::abs(y.col(j).sum() - 1.0) < 1e-12);
  Matrix<double> z = x;
  softmax<double>(z, z);
  CHECK(rel_error(z, y) == 0.0);
  Matrix<double> ls = x;
  log_softmax<double>(ls, ls);
  CHECK(rel_error(ls.array().exp().matrix(), y) <= 1e-12);
}

TEST_CASE("softmax and log_softmax backward equal finite differences (double)") {
  Rng rng(3);
  Matrix<double> x(6, 3), w(6, 3);
  fill_normal(rng, x, 0.0, 2.0);
  fill_normal(rng, w);
  Matrix<double> y(6, 3), dx(6, 3);

  auto loss_sm = [&] {
    Matrix<double> t(6, 3);
    softmax<double>(x, t);
    return (t.array() * w.array()).sum();
  };
  softmax<double>(x, y);
  softmax_backward<double>(y, w, dx);
  CHECK(rel_error(dx, numeric_gradient(loss_sm, x)) <= 1e-7);

  auto loss_ls = [&] {
    Matrix<double> t(6, 3);
    log_softmax<double>(x, t);
    return (t.array() * w.array()).sum();
  };
  log_softmax<double>(x, y);
  log_softmax_backward<double>(y, w, dx);
  CHECK(rel_error(dx, numeric_gradient(loss_ls, x)) <= 1e-7);
}
