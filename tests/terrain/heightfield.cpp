// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/terrain/heightfield.hpp"

#include <doctest/doctest.h>

#include <limits>

using namespace cmoe;

namespace {
// 4 x 3 cells of 0.5 m at origin (1, 2); h(i, j) = 10 i + j
Heightfield ramp() {
  Heightfield h = make_heightfield(4, 3, 0.5, 1.0, 2.0);
  for (Index i = 0; i < 4; ++i)
    for (Index j = 0; j < 3; ++j) h.heights(i, j) = static_cast<float>(10 * i + j);
  return h;
}
}  // namespace

TEST_CASE("heightfield world and grid coordinates") {
  const Heightfield h = ramp();
  CHECK(h.grid_x(1.0) == 0.0);
  CHECK(h.grid_x(2.25) == doctest::Approx(2.5));
  CHECK(h.world_y(2) == doctest::Approx(3.0));
  CHECK(h.contains(2.5, 3.0));
  CHECK_FALSE(h.contains(0.9, 2.5));
  CHECK(validate(h).ok());
  Heightfield bad = h;
  bad.heights(1, 1) = std::numeric_limits<float>::quiet_NaN();
  CHECK_FALSE(validate(bad).ok());
}

TEST_CASE("height read-outs equal hand computation") {
  const Heightfield h = ramp();
  // world (1.6, 2.3): grid (1.2, 0.6), cell (1, 0)
  const double x = 1.6, y = 2.3;
  CHECK(height_at(h, x, y, HeightReadout::Nearest) == doctest::Approx(11.0));  // round(1.2, 0.6)
  CHECK(height_at(h, x, y, HeightReadout::Min3) == doctest::Approx(10.0));     // min(10, 20, 11)
  CHECK(height_at(h, x, y, HeightReadout::Mean3) == doctest::Approx(41.0 / 3.0));
  CHECK(height_at(h, x, y, HeightReadout::Mean4) == doctest::Approx((2 * 10 + 20 + 0) / 4.0));
  // bilinear of a function linear in i and j is exact: 10 * 1.2 + 0.6
  CHECK(height_at(h, x, y, HeightReadout::Bilinear) == doctest::Approx(12.6));
  // outside: the border cells
  CHECK(height_at(h, -5.0, -5.0, HeightReadout::Nearest) == doctest::Approx(0.0));
  CHECK(height_at(h, 50.0, 50.0, HeightReadout::Nearest) == doctest::Approx(32.0));
  CHECK(height_at(h, 50.0, 50.0, HeightReadout::Bilinear) == doctest::Approx(32.0));
  CHECK(height_at(h, std::numeric_limits<double>::quiet_NaN(), 2.0, HeightReadout::Bilinear) ==
        doctest::Approx(0.0));
}

TEST_CASE("edge mask marks vertical faces and dilates them") {
  Heightfield h = make_heightfield(10, 5, 0.05);
  for (Index i = 5; i < 10; ++i) h.heights.row(i).setConstant(0.2f);  // a 0.2 m step at i = 5
  const auto bare = edge_mask(h, 0.1, 0);
  for (Index i = 0; i < 10; ++i) CHECK((bare(i, 2) != 0) == (i == 4 || i == 5));
  const auto dilated = edge_mask(h, 0.1, 1);
  for (Index i = 0; i < 10; ++i) CHECK((dilated(i, 0) != 0) == (i >= 3 && i <= 6));
  CHECK(edge_mask(h, 0.3, 1).sum() == 0);  // below the threshold: no edge
}
