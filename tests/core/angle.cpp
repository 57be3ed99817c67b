// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/core/angle.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>

using namespace cmoe;

TEST_CASE("wrap_to_pi brings an angle within pi of zero") {
  CHECK(kPi == doctest::Approx(std::acos(-1.0)).epsilon(1e-16));
  CHECK(wrap_to_pi(0.0) == 0.0);
  CHECK(wrap_to_pi(1.0) == 1.0);  // already in range: unchanged, bit for bit
  CHECK(wrap_to_pi(-3.0) == -3.0);
  CHECK(wrap_to_pi(6.0) == doctest::Approx(6.0 - 2 * kPi));  // -0.2832
  CHECK(wrap_to_pi(-6.0) == doctest::Approx(2 * kPi - 6.0));
  CHECK(wrap_to_pi(3.0 + 4 * kPi) == doctest::Approx(3.0));  // whole turns go
  CHECK(wrap_to_pi(-2.5 - 6 * kPi) == doctest::Approx(-2.5));
  // the turn between two headings either side of the cut at pi is short
  CHECK(wrap_to_pi(3.1 - (-3.1)) == doctest::Approx(6.2 - 2 * kPi));
  for (double a = -50.0; a <= 50.0; a += 0.37) {
    const double w = wrap_to_pi(a);
    CHECK(std::abs(w) <= kPi);
    CHECK(std::cos(w) == doctest::Approx(std::cos(a)));
    CHECK(std::sin(w) == doctest::Approx(std::sin(a)));
  }
  CHECK(std::isnan(wrap_to_pi(std::numeric_limits<double>::quiet_NaN())));
  CHECK(std::isnan(wrap_to_pi(std::numeric_limits<double>::infinity())));
}
