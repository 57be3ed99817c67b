// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/core/sincos.hpp"
#include "cmoe/core/rng.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <vector>

using namespace cmoe;

namespace {
// error of `got` in units of the last place of the double nearest the long double reference
double ulp_error(double got, long double want) {
  const double w = static_cast<double>(want);
  const double ulp = std::nextafter(std::abs(w), std::numeric_limits<double>::infinity()) - std::abs(w);
  return static_cast<double>(std::abs(static_cast<long double>(got) - want) / static_cast<long double>(ulp));
}

template <int N>
double max_ulp_over(const std::vector<double>& xs) {
  double worst = 0;
  for (std::size_t b = 0; b < xs.size(); b += N) {
    const int n = static_cast<int>(std::min<std::size_t>(N, xs.size() - b));
    double s[N], c[N];
    detail::sincos_block<N>(&xs[b], n, s, c);
    for (int i = 0; i < n; ++i) {
      const long double x = xs[b + static_cast<std::size_t>(i)];
      worst = std::max({worst, ulp_error(s[i], std::sin(x)), ulp_error(c[i], std::cos(x))});
    }
  }
  return worst;
}
}  // namespace

TEST_CASE("sincos_block is within 2 ulp of the long double sine and cosine") {
  Rng rng(7);
  std::vector<double> joint, wide, quarters;
  for (int i = 0; i < 200000; ++i) joint.push_back(rng.uniform(-3.5, 3.5));  // joint angles
  for (int i = 0; i < 200000; ++i) wide.push_back(rng.uniform(-1000.0, 1000.0));
  // the quadrant boundaries and their neighbours, where the reduction cancels most
  for (int k = -400; k <= 400; ++k) {
    const double x = k * 0.78539816339744830962;
    quarters.insert(quarters.end(), {x, std::nextafter(x, -1e300), std::nextafter(x, 1e300)});
  }
  for (const auto* xs : {&joint, &wide, &quarters}) {
    CHECK(max_ulp_over<16>(*xs) <= 2.0);
    CHECK(max_ulp_over<8>(*xs) <= 2.0);
    CHECK(max_ulp_over<4>(*xs) <= 2.0);
  }
}

TEST_CASE("sincos_block gives libm's values where it does not reduce: huge, infinite and NaN angles") {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  const double x[8] = {0.5, 3.0e6, -1.0e300, inf, -inf, nan, 1e-310, -0.0};
  double s[8], c[8];
  detail::sincos_block<8>(x, 8, s, c);
  for (int i = 0; i < 8; ++i) {
    if (std::isnan(std::sin(x[i]))) {
      CHECK(std::isnan(s[i]));
      CHECK(std::isnan(c[i]));
    } else {
      CHECK(s[i] == std::sin(x[i]));
      CHECK(c[i] == std::cos(x[i]));
    }
  }
}

TEST_CASE("sincos_block writes only the first n results, and tiny and signed-zero angles keep sin x = x") {
  const double x[3] = {1e-300, -0.0, 2.0};
  double s[8], c[8];
  for (int i = 0; i < 8; ++i) s[i] = c[i] = 42.0;
  detail::sincos_block<8>(x, 3, s, c);
  CHECK(s[0] == 1e-300);
  CHECK(c[0] == 1.0);
  CHECK(s[1] == 0.0);
  CHECK(std::signbit(s[1]));
  CHECK(c[1] == 1.0);
  CHECK(std::abs(s[2] - std::sin(2.0)) <= 2.3e-16);
  for (int i = 3; i < 8; ++i) CHECK((s[i] == 42.0 && c[i] == 42.0));
  detail::sincos_block<4>(x, 0, s, c);  // nothing to do
  CHECK(s[0] == 1e-300);
}
