// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/terrain/curriculum.hpp"
#include "cmoe/terrain/generators.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

using namespace cmoe;

namespace {

// The paper's table (its "Terrain description"), the independent reference of these tests.
struct Range {
  double lo, hi;
};
constexpr Range kSlopeDeg{0, 20}, kStairs{0.05, 0.23}, kGap{0.1, 0.8}, kHurdleH{0.2, 0.4},
    kHurdleW{0.1, 0.3}, kDiscrete{0.1, 0.2}, kMix1Step{0.1, 0.15}, kBridge{0.5, 1.0},
    kBridgeStep{0.1, 0.25};
constexpr double kHs = 0.05;

bool in(double v, Range r, double slack = 1e-6) { return v >= r.lo - slack && v <= r.hi + slack; }

Terrain smooth(TerrainType t, double d, std::uint64_t seed = 1) {
  TerrainTileConfig c;
  c.roughness = false;
  Rng rng(seed);
  return generate_terrain(t, d, c, rng);
}

// heights along the tile's middle (y = width / 2)
std::vector<double> profile(const Heightfield& h) {
  std::vector<double> z;
  for (Index i = 0; i < h.nx(); ++i) z.push_back(h.heights(i, h.ny() / 2));
  return z;
}

// the jumps between neighbouring cells larger than 1 cm
std::vector<double> jumps(const std::vector<double>& z) {
  std::vector<double> j;
  for (std::size_t i = 0; i + 1 < z.size(); ++i)
    if (std::abs(z[i + 1] - z[i]) > 0.01) j.push_back(z[i + 1] - z[i]);
  return j;
}

// lengths (m) of the runs where pred(z) holds
template <class P>
std::vector<double> runs(const std::vector<double>& z, P pred) {
  std::vector<double> r;
  double len = 0;
  for (double v : z) {
    if (pred(v)) {
      len += kHs;
    } else if (len > 0) {
      r.push_back(len);
      len = 0;
    }
  }
  if (len > 0) r.push_back(len);
  return r;
}

}  // namespace

TEST_CASE("terrain features measured from the grid fall in the paper's ranges") {
  for (double d : {0.0, 0.5, 1.0}) {
    INFO("difficulty " << d);
    {  // slope: steepest gradient on the ramp
      const Terrain t = smooth(TerrainType::Slope, d);
      const auto z = profile(t.field);
      double g = 0;
      for (std::size_t i = 0; i + 1 < z.size(); ++i) g = std::max(g, std::abs(z[i + 1] - z[i]) / kHs);
      const double deg = std::atan(g) * 180.0 / 3.14159265358979323846;
      CHECK(in(deg, kSlopeDeg, 0.01));
      CHECK(deg == doctest::Approx(20.0 * d).epsilon(1e-3));
    }
    for (TerrainType st : {TerrainType::StairsUp, TerrainType::StairsDown}) {
      const Terrain t = smooth(st, d);
      const auto j = jumps(profile(t.field));
      REQUIRE(j.size() >= 10);
      for (double v : j) {
        CHECK(in(std::abs(v), kStairs));
        CHECK((v > 0) == (st == TerrainType::StairsUp));
      }
    }
    {  // gaps: widths and depths
      const Terrain t = smooth(TerrainType::Gap, d);
      const auto z = profile(t.field);
      const auto w = runs(z, [](double v) { return v < -0.4; });
      REQUIRE(w.size() == 4);
      for (double v : w) {
        CHECK(in(v, kGap, kHs + 1e-6));
        CHECK(std::abs(v - (0.1 + 0.7 * d)) <= kHs + 1e-6);
      }
      for (double v : z) CHECK(v >= -1.5 - 1e-6);
    }
    {  // hurdles: heights and widths
      const Terrain t = smooth(TerrainType::Hurdle, d);
      const auto z = profile(t.field);
      const auto w = runs(z, [](double v) { return v > 0.1; });
      REQUIRE(w.size() == 4);
      for (double v : w) CHECK(in(v, kHurdleW, kHs + 1e-6));
      for (double v : z)
        if (v > 0.1) CHECK(in(v, kHurdleH));
    }
    {  // discrete: the largest protrusion
      const Terrain t = smooth(TerrainType::Discrete, d);
      const double h = t.field.heights.cwiseAbs().maxCoeff();
      CHECK(in(h, kDiscrete));
    }
    {  // mix1: gaps and rising steps
      const Terrain t = smooth(TerrainType::Mix1, d);
      const auto z = profile(t.field);
      const auto w = runs(z, [&](double v) { return v < -0.4; });
      REQUIRE(w.size() >= 2);
      for (double v : w) CHECK(in(v, kGap, kHs + 1e-6));
      int steps = 0;
      for (double v : jumps(z))
        if (v > 0 && v < 0.3) {
          CHECK(in(v, kMix1Step));
          ++steps;
        }
      CHECK(steps >= 2);
    }
    {  // mix2: the bridge's width across y, and the steps on it
      const Terrain t = smooth(TerrainType::Mix2, d);
      const Index i = static_cast<Index>(3.5 / kHs);  // on the bridge
      std::vector<double> across;
      for (Index j = 0; j < t.field.ny(); ++j) across.push_back(t.field.heights(i, j));
      const auto w = runs(across, [](double v) { return v > -0.5; });
      REQUIRE(w.size() == 1);
      CHECK(in(w[0], kBridge, kHs + 1e-6));
      int steps = 0;
      for (double v : jumps(profile(t.field)))
        if (v > 0) {
          CHECK(in(v, kBridgeStep));
          ++steps;
        }
      CHECK(steps >= 3);
    }
  }
}

TEST_CASE("roughness stays within its amplitude and generation is deterministic") {
  TerrainTileConfig c;
  Rng r1(4), r2(4), r3(4);
  const Terrain a = generate_terrain(TerrainType::StairsUp, 1.0, c, r1);
  const Terrain b = generate_terrain(TerrainType::StairsUp, 1.0, c, r2);
  CHECK(a.field.heights == b.field.heights);
  c.roughness = false;
  const Terrain s = generate_terrain(TerrainType::StairsUp, 1.0, c, r3);
  CHECK(a.features.roughness >= 0.01);
  CHECK(a.features.roughness <= 0.03);
  CHECK((a.field.heights - s.field.heights).cwiseAbs().maxCoeff() <= a.features.roughness + 1e-6);
  CHECK(validate(a.field).ok());
}

TEST_CASE("the paper's runways and mixed course") {
  Rng rng(2);
  for (TerrainType t : kPaperTerrains) {
    INFO(std::string(to_string(t)));
    const Terrain r = make_runway(t, 1.0, rng);
    CHECK(r.field.length_x() == doctest::Approx(18.0));
    CHECK(r.field.length_y() == doctest::Approx(3.0));
    // the robot starts on flat ground
    CHECK(std::abs(height_at(r.field, 1.0, 1.5, HeightReadout::Nearest)) <= 0.03 + 1e-6);
  }
  std::vector<double> starts;
  const Heightfield course = make_course(paper_mixed_course(), rng, &starts);
  REQUIRE(starts.size() == 4);
  CHECK(course.length_x() == doctest::Approx(27.0));
  // hurdles of 0.3 m in the first segment, gaps of 0.6 m in the last
  const auto z = profile(course);
  const Index s3 = static_cast<Index>(starts[3] / kHs);
  const std::vector<double> first(z.begin(), z.begin() + static_cast<long>(starts[1] / kHs));
  for (double v : first)
    if (v > 0.1) CHECK(v == doctest::Approx(0.3));
  const double base = z[static_cast<std::size_t>(s3)];
  const std::vector<double> last(z.begin() + s3, z.end());
  const auto gaps = runs(last, [&](double v) { return v < base - 0.4; });
  REQUIRE(gaps.size() == 3);
  for (double g : gaps) CHECK(std::abs(g - 0.6) <= kHs + 1e-6);
}

TEST_CASE("curriculum levels follow the promotion and demotion rule") {
  CurriculumConfig c;
  Rng rng(1);
  // c_x = 0.8 m/s over 20 s: promote above 12.8 m, demote below 6.4 m
  CHECK(next_terrain_level(3, 13.0, 0.8, c, rng) == 4);
  CHECK(next_terrain_level(3, 6.0, 0.8, c, rng) == 2);
  CHECK(next_terrain_level(3, 10.0, 0.8, c, rng) == 3);
  CHECK(next_terrain_level(0, 1.0, 0.8, c, rng) == 0);
  const Index top = next_terrain_level(9, 20.0, 0.8, c, rng);
  CHECK(top >= 0);
  CHECK(top < 10);
  CHECK(level_difficulty(9, 10) == doctest::Approx(1.0));
  CHECK(level_difficulty(0, 10) == 0.0);
}

TEST_CASE("the curriculum grid holds every type at every level") {
  CurriculumConfig c;
  c.n_levels = 3;
  TerrainTileConfig tile;
  tile.length = 6.0;
  tile.width = 4.0;
  tile.roughness = false;
  Rng rng(1);
  const CurriculumGrid g = make_curriculum_grid(c, tile, rng);
  CHECK(g.field.nx() == 3 * 120);
  CHECK(g.field.ny() == 8 * 80);
  REQUIRE(g.features.size() == 24);
  CHECK(g.features[2 * 8 + 0].slope_deg == doctest::Approx(20.0));  // top level, slope column
  double x = 0, y = 0;
  g.origin(1, 3, x, y);
  Index level = -1, col = -1;
  g.tile_at(x, y, level, col);
  CHECK(level == 1);
  CHECK(col == 3);
}
