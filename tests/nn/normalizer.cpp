// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/normalizer.hpp"
#include "cmoe/core/rng.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("EmpiricalNormalizer follows rsl_rl's running update (float)") {
  const Json& g = golden("nn.json")["normalizer"];
  const Matrix<float> x = as_batch<float>(g["x"]);
  EmpiricalNormalizer<float> nz(x.rows(), g["eps"].get<double>());
  for (const auto& b : g["batches"]) update(nz, as_batch<float>(b));
  CHECK(nz.count == g["count"].get<std::int64_t>());
  CHECK(rel_error(nz.mean, as_vector<float>(g["mean"])) <= 1e-5);
  CHECK(rel_error(nz.var, as_vector<float>(g["var"])) <= 1e-5);
  CHECK(rel_error(nz.stddev, as_vector<float>(g["std"])) <= 1e-5);
  Matrix<float> y(x.rows(), x.cols()), back(x.rows(), x.cols());
  normalize(nz, x, y);
  CHECK(rel_error(y, as_batch<float>(g["y"])) <= 1e-5);
  denormalize(nz, y, back);
  CHECK(rel_error(back, x) <= 1e-6);
}

TEST_CASE("normaliser: until stops updates and backward equals finite differences") {
  Rng rng(8);
  Matrix<double> b1(3, 10), b2(3, 10);
  fill_normal(rng, b1, 2.0, 1.0);
  fill_normal(rng, b2, -2.0, 1.0);
  EmpiricalNormalizer<double> nz(3, 1e-2, 10);
  update(nz, b1);
  const Vector<double> mean_after_first = nz.mean;
  update(nz, b2);
  CHECK(nz.count == 10);
  CHECK(nz.mean == mean_after_first);
  // the first batch's statistics exactly (rate 1 on the first update)
  CHECK(rel_error(nz.mean, b1.rowwise().mean()) <= 1e-12);

  Matrix<double> x(3, 2), w(3, 2), dx(3, 2);
  fill_normal(rng, x);
  fill_normal(rng, w);
  auto loss = [&] {
    Matrix<double> y(3, 2);
    normalize(nz, x, y);
    return (y.array() * w.array()).sum();
  };
  normalize_backward(nz, w, dx);
  CHECK(rel_error(dx, numeric_gradient(loss, x)) <= 1e-7);
}
