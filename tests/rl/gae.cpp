// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/rl/gae.hpp"

#include "../support/approx.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("GAE equals a hand computation with a done in the middle") {
  // T = 3, N = 1, gamma = lambda = 0.5, done after step 1, bootstrap value 2:
  //   t = 2: delta = 3 + 0.5 * 2 - 1.5 = 2.5              A = 2.5               R = 4
  //   t = 1: delta = 2 - 1 = 1 (done: no bootstrap)       A = 1                 R = 2
  //   t = 0: delta = 1 + 0.5 * 1 - 0.5 = 1                A = 1 + 0.25 * 1      R = 1.75
  Matrix<double> r(1, 3), v(1, 3), d(1, 3), last(1, 1), ret(1, 3), adv(1, 3);
  r << 1, 2, 3;
  v << 0.5, 1, 1.5;
  d << 0, 1, 0;
  last << 2;
  compute_gae<double>(r, v, d, last, 0.5, 0.5, ret, adv);
  CHECK(ret(0, 0) == doctest::Approx(1.75));
  CHECK(ret(0, 1) == doctest::Approx(2.0));
  CHECK(ret(0, 2) == doctest::Approx(4.0));
  CHECK(adv(0, 0) == doctest::Approx(1.25));
  CHECK(adv(0, 1) == doctest::Approx(1.0));
  CHECK(adv(0, 2) == doctest::Approx(2.5));
  // mean 19/12, unbiased variance (1/9 + 49/144 + 121/144) / 2 = 31/48
  normalize_advantages<double>(adv);
  const double mean = 19.0 / 12.0, sd = std::sqrt(31.0 / 48.0) + 1e-8;
  CHECK(adv(0, 0) == doctest::Approx((1.25 - mean) / sd));
  CHECK(adv(0, 2) == doctest::Approx((2.5 - mean) / sd));
}

TEST_CASE("GAE interleaves environments step-major") {
  // two environments with different data must not mix: env 1 equals a run on its own
  Matrix<double> r(1, 4), v(1, 4), d(1, 4), last(1, 2), ret(1, 4), adv(1, 4);
  r << 1, 10, 2, 20;  // (t0 e0, t0 e1, t1 e0, t1 e1)
  v << 0, 5, 1, 6;
  d << 0, 0, 0, 1;
  last << 3, 7;
  compute_gae<double>(r, v, d, last, 0.9, 0.8, ret, adv);
  Matrix<double> r1(1, 2), v1(1, 2), d1(1, 2), l1(1, 1), ret1(1, 2), adv1(1, 2);
  r1 << 10, 20;
  v1 << 5, 6;
  d1 << 0, 1;
  l1 << 7;
  compute_gae<double>(r1, v1, d1, l1, 0.9, 0.8, ret1, adv1);
  CHECK(ret(0, 1) == doctest::Approx(ret1(0, 0)));
  CHECK(ret(0, 3) == doctest::Approx(ret1(0, 1)));
  CHECK(ret(0, 3) == doctest::Approx(20.0));  // done: no bootstrap from 7
}

TEST_CASE("GAE and advantage normalisation match rsl_rl in PyTorch") {
  const Json& g = golden("ppo.json")["gae"];
  const Index T = g["T"], N = g["N"];
  // torch (T, N) row-major is exactly cmoe's step-major order t N + e
  auto row = [&](const char* k) {
    const Matrix<double> mt = as_matrix<double>(g[k]).transpose();  // (N x T): t N + e in memory
    return Matrix<double>(Eigen::Map<const Matrix<double>>(mt.data(), 1, T * N));
  };
  const Matrix<double> r = row("rewards"), v = row("values"), d = row("dones");
  const Matrix<double> last = as_vector<double>(g["last_values"]).transpose();
  Matrix<double> ret(1, T * N), adv(1, T * N);
  compute_gae<double>(r, v, d, last, g["gamma"], g["lambda"], ret, adv);
  CHECK(rel_error(ret, row("returns")) <= 1e-12);
  CHECK(rel_error(adv, row("advantages")) <= 1e-12);
  normalize_advantages<double>(adv);
  CHECK(rel_error(adv, row("normalized_advantages")) <= 1e-12);
  // in float, to float precision
  Matrix<float> retf(1, T * N), advf(1, T * N);
  compute_gae<float>(r.cast<float>(), v.cast<float>(), d.cast<float>(), last.cast<float>(),
                     g["gamma"], g["lambda"], retf, advf);
  CHECK(rel_error(retf, row("returns")) <= 1e-6);
}
