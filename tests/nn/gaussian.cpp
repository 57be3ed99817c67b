// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/gaussian.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("diagonal Gaussian matches torch.distributions.Normal and rsl_rl's KL (float)") {
  const Json& g = golden("nn.json")["gaussian"];
  const Matrix<float> mu = as_batch<float>(g["mu"]);
  const Vector<float> sd = as_vector<float>(g["std"]);
  const Matrix<float> a = as_batch<float>(g["actions"]);
  const Index B = mu.cols(), n = mu.rows();

  Vector<float> logp(B);
  gaussian_log_prob<float>(mu, sd, a, logp);
  CHECK(rel_error(logp, as_vector<float>(g["log_prob"])) <= 1e-5);

  Matrix<float> dmu(n, B), dsd(n, 1);
  gaussian_log_prob_backward<float>(mu, sd, a, as_vector<float>(g["w"]), dmu, dsd);
  CHECK(rel_error(dmu, as_batch<float>(g["dmu"])) <= 1e-5);
  CHECK(rel_error(dsd, as_vector<float>(g["dstd"])) <= 1e-5);

  Vector<float> h(B);
  gaussian_entropy<float>(sd, h);
  CHECK(rel_error(h, as_vector<float>(g["entropy"])) <= 1e-5);
  gaussian_entropy_backward<float>(sd, as_vector<float>(g["v"]), dsd);
  CHECK(rel_error(dsd, as_vector<float>(g["dstd_entropy"])) <= 1e-5);

  Vector<float> kl(B);
  gaussian_kl<float>(as_batch<float>(g["mu_old"]), as_batch<float>(g["sigma_old"]), mu, sd, kl);
  CHECK(rel_error(kl, as_vector<float>(g["kl"])) <= 1e-5);
}

TEST_CASE("Gaussian gradients equal finite differences, shared and per-sample sigma (double)") {
  Rng rng(5);
  const Index n = 4, B = 3;
  Matrix<double> mu(n, B), a(n, B), sig_each(n, B);
  Vector<double> sig(n), w(B);
  fill_normal(rng, mu);
  fill_normal(rng, a);
  fill_uniform(rng, sig, 0.3, 1.5);
  fill_uniform(rng, sig_each, 0.3, 1.5);
  fill_normal(rng, w);

  for (int variant = 0; variant < 2; ++variant) {
    CAPTURE(variant);
    Matrix<double> s = variant == 0 ? Matrix<double>(sig) : sig_each;
    auto loss = [&] {
      Vector<double> lp(B);
      gaussian_log_prob<double>(mu, s, a, lp);
      return lp.dot(w);
    };
    Matrix<double> dmu(n, B), ds(s.rows(), s.cols());
    gaussian_log_prob_backward<double>(mu, s, a, w, dmu, ds);
    CHECK(rel_error(dmu, numeric_gradient(loss, mu)) <= 1e-7);
    CHECK(rel_error(ds, numeric_gradient(loss, s)) <= 1e-7);

    auto ent = [&] {
      Vector<double> h(B);
      gaussian_entropy<double>(s, h);
      return h.dot(w);
    };
    gaussian_entropy_backward<double>(s, w, ds);
    CHECK(rel_error(ds, numeric_gradient(ent, s)) <= 1e-7);
  }
}

TEST_CASE("KL of a distribution to itself is ~0 and grows with the mean shift") {
  const Index n = 12;
  Matrix<double> mu = Matrix<double>::Zero(n, 2);
  Vector<double> s = Vector<double>::Constant(n, 0.7);
  Matrix<double> mu2 = mu;
  mu2.col(1).array() += 0.5;
  Vector<double> kl(2);
  gaussian_kl<double>(mu, s, mu2, s, kl);
  // rsl_rl's 1e-5 inside the log: n * log(1 + 1e-5) at identical distributions
  CHECK(std::abs(kl(0) - n * std::log(1.0 + 1e-5)) < 1e-12);
  CHECK(kl(1) == doctest::Approx(n * std::log(1.0 + 1e-5) + n * 0.25 / (2 * 0.49)));
}

TEST_CASE("sampling: right moments, same seed same actions") {
  const Index n = 3, B = 20000;
  Matrix<double> mu(n, B);
  mu.row(0).setConstant(1.0);
  mu.row(1).setConstant(-2.0);
  mu.row(2).setConstant(0.0);
  Vector<double> s(n);
  s << 0.5, 1.0, 2.0;
  Matrix<double> a(n, B), b(n, B);
  Rng r1(9), r2(9);
  gaussian_sample<double>(r1, mu, s, a);
  gaussian_sample<double>(r2, mu, s, b);
  CHECK(a == b);
  for (Index i = 0; i < n; ++i) {
    const double mean = a.row(i).mean();
    const double sd = std::sqrt((a.row(i).array() - mean).square().mean());
    CHECK(std::abs(mean - mu(i, 0)) < 5 * s(i) / std::sqrt(double(B)));
    CHECK(std::abs(sd - s(i)) < 0.03 * s(i));
  }
}
