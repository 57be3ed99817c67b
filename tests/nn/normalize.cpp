// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/normalize.hpp"
#include "cmoe/core/rng.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("l2_normalize matches F.normalize, a clamped column included (float)") {
  const Json& g = golden("nn.json")["l2_normalize"];
  const Matrix<float> x = as_batch<float>(g["x"]);
  Matrix<float> y(x.rows(), x.cols()), dx(x.rows(), x.cols());
  l2_normalize<float>(x, y);
  CHECK(rel_error(y, as_batch<float>(g["y"])) <= 1e-5);
  l2_normalize_backward<float>(x, y, as_batch<float>(g["dy"]), dx);
  // column 3 has norm ~1e-14 < eps: its gradient is dy / eps (1e12 scale), so compare per column
  const Matrix<float> ref = as_batch<float>(g["dx"]);
  for (Index j = 0; j < x.cols(); ++j) {
    CAPTURE(j);
    CHECK(rel_error(dx.col(j), ref.col(j)) <= 1e-5);
  }
}

TEST_CASE("l2_normalize gives unit columns and its backward equals finite differences") {
  Rng rng(4);
  Matrix<double> x(16, 5), w(16, 5);
  fill_normal(rng, x);
  fill_normal(rng, w);
  Matrix<double> y(16, 5), dx(16, 5);
  l2_normalize<double>(x, y);
  for (Index j = 0; j < 5; ++j) CHECK(std::abs(y.col(j).norm() - 1.0) < 1e-12);
  auto loss = [&] {
    Matrix<double> t(16, 5);
    l2_normalize<double>(x, t);
    return (t.array() * w.array()).sum();
  };
  l2_normalize_backward<double>(x, y, w, dx);
  CHECK(rel_error(dx, numeric_gradient(loss, x)) <= 1e-7);
  // zero column: defined output (zeros), no NaN
  Matrix<double> z = Matrix<double>::Zero(4, 1), zy(4, 1);
  l2_normalize<double>(z, zy);
  CHECK(zy.isZero());
}
