// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/core/rng.hpp"
#include "cmoe/core/types.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

using namespace cmoe;

TEST_CASE("same seed gives the same sequence and another seed another") {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const auto x = a.next_u64();
    CHECK(x == b.next_u64());
    differs = differs || x != c.next_u64();
  }
  CHECK(differs);
  Rng z(0);
  CHECK(z.next_u64() != 0);  // splitmix seeding: seed 0 is a valid state
}

TEST_CASE("uniform draws lie in the unit interval with the right moments") {
  Rng rng(1);
  const int n = 200000;
  double sum = 0, sq = 0;
  float fmin = 1, fmax = 0;
  for (int i = 0; i < n; ++i) {
    const double u = rng.uniform();
    REQUIRE(u >= 0.0);
    REQUIRE(u < 1.0);
    sum += u;
    sq += u * u;
    const float f = rng.uniform_float();
    REQUIRE(f >= 0.0f);
    REQUIRE(f < 1.0f);
    fmin = std::min(fmin, f);
    fmax = std::max(fmax, f);
  }
  const double mean = sum / n, var = sq / n - mean * mean;
  // standard error of the mean is sqrt(1/12/n) = 6.5e-4; allow 5 sigma
  CHECK(std::abs(mean - 0.5) < 5 * std::sqrt(1.0 / 12.0 / n));
  CHECK(std::abs(var - 1.0 / 12.0) < 2e-3);
  CHECK(fmin < 1e-3f);
  CHECK(fmax > 0.999f);
  const double r = Rng(5).uniform(-2.0, 3.0);
  CHECK(r >= -2.0);
  CHECK(r < 3.0);
}

TEST_CASE("normal draws have mean 0, variance 1 and Gaussian tails") {
  Rng rng(2);
  const int n = 200000;
  double sum = 0, sq = 0, quart = 0;
  int beyond2 = 0;
  for (int i = 0; i < n; ++i) {
    const double x = rng.normal();
    sum += x;
    sq += x * x;
    quart += x * x * x * x;
    beyond2 += std::abs(x) > 2.0;
  }
  const double mean = sum / n, var = sq / n - mean * mean;
  CHECK(std::abs(mean) < 5.0 / std::sqrt(n));
  CHECK(std::abs(var - 1.0) < 0.02);
  CHECK(std::abs(quart / n - 3.0) < 0.1);  // kurtosis of a normal
  // P(|x| > 2) = 0.0455; binomial sd = sqrt(n p (1-p)) ~ 93
  CHECK(std::abs(beyond2 - 0.0455 * n) < 5 * 93);
  Rng r2(3);
  const double y = r2.normal(10.0, 0.5);
  CHECK(std::abs(y - 10.0) < 5.0);
}

TEST_CASE("uniform_int is unbiased over a small range (chi-square)") {
  Rng rng(9);
  const int k = 7, n = 70000;
  std::vector<int> counts(k, 0);
  for (int i = 0; i < n; ++i) {
    const auto v = rng.uniform_int(k);
    REQUIRE(v < static_cast<std::uint64_t>(k));
    ++counts[static_cast<std::size_t>(v)];
  }
  double chi2 = 0;
  for (int c : counts) chi2 += (c - n / double(k)) * (c - n / double(k)) / (n / double(k));
  CHECK(chi2 < 22.46);  // 99.9% quantile of chi-square with 6 degrees of freedom
  CHECK(rng.uniform_int(0) == 0);
  CHECK(rng.uniform_int(1) == 0);
}

TEST_CASE("random_permutation is a permutation, and differs by seed") {
  std::vector<int> p(1000), q(1000);
  Rng a(4), b(5);
  random_permutation(a, p);
  random_permutation(b, q);
  std::vector<int> sorted = p;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < 1000; ++i) CHECK(sorted[static_cast<std::size_t>(i)] == i);
  CHECK(p != q);
  int fixed = 0;
  for (int i = 0; i < 1000; ++i) fixed += p[static_cast<std::size_t>(i)] == i;
  CHECK(fixed < 10);  // a random permutation has about 1 fixed point
}

TEST_CASE("split, jump and state restore") {
  Rng a(11);
  Rng child = a.split();
  Rng b(11);
  b.next_u64();  // a advanced by exactly one draw
  CHECK(a.next_u64() == b.next_u64());
  CHECK(child.next_u64() != Rng(11).next_u64());

  // jump is a polynomial in the GF(2)-linear transition, hence linear in the state
  Rng j1(12), j2(21), j3(0);
  Rng::State s3;
  for (int w = 0; w < 4; ++w) s3.s[w] = j1.state().s[w] ^ j2.state().s[w];
  j3.set_state(s3);
  const Rng::State before = j1.state();
  j1.jump();
  j2.jump();
  j3.jump();
  for (int w = 0; w < 4; ++w) CHECK(j3.state().s[w] == (j1.state().s[w] ^ j2.state().s[w]));
  CHECK(j1.state().s != before.s);

  Rng s(13);
  s.normal();  // leaves a cached spare
  const Rng::State st = s.state();
  const double x1 = s.normal(), x2 = s.normal();
  s.set_state(st);
  CHECK(s.normal() == x1);
  CHECK(s.normal() == x2);
}

TEST_CASE("fill helpers cover every coefficient of a block") {
  Rng rng(6);
  Matrix<float> m = Matrix<float>::Zero(4, 5);
  fill_uniform(rng, m.block(1, 1, 2, 3), 1.0, 2.0);
  CHECK(m.block(1, 1, 2, 3).minCoeff() >= 1.0f);
  CHECK(m.col(0).isZero());
  CHECK(m.row(3).isZero());
  Vector<double> v(1000);
  fill_normal(rng, v, 5.0, 0.1);
  CHECK(std::abs(v.mean() - 5.0) < 0.02);
}
