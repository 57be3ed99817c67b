// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/terrain/elevation_map.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>

using namespace cmoe;

namespace {
constexpr double kHalfPi = 1.57079632679489661923;
}

namespace {
// a plane h = a x + b y on a fine grid around the origin (bilinear reads it exactly)
Heightfield plane(double a, double b) {
  Heightfield h = make_heightfield(201, 201, 0.05, -5.0, -5.0);
  for (Index i = 0; i < h.nx(); ++i)
    for (Index j = 0; j < h.ny(); ++j)
      h.heights(i, j) = static_cast<float>(a * h.world_x(i) + b * h.world_y(j));
  return h;
}
}  // namespace

TEST_CASE("elevation map: layout, x outer, and the absolute frame") {
  const Heightfield h = plane(1.0, 0.0);  // h = x
  ElevationMapConfig c;
  c.readout = HeightReadout::Bilinear;
  MapPose p;
  p.x = 1.0;
  p.y = 0.5;
  Vector<float> out(c.size());
  sample_elevation_map(h, c, p, out);
  REQUIRE(out.size() == 77);
  for (Index ix = 0; ix < 11; ++ix)
    for (Index iy = 0; iy < 7; ++iy)
      CHECK(out(ix * 7 + iy) == doctest::Approx(1.0 + (-0.1 + 0.1 * ix)).epsilon(1e-5));
}

TEST_CASE("elevation map: yaw alignment and offsets") {
  const Heightfield h = plane(1.0, 0.0);  // h = x
  ElevationMapConfig c;
  c.readout = HeightReadout::Bilinear;
  MapPose p;
  p.yaw = kHalfPi;  // facing +y
  Vector<float> out(c.size());
  // the authors' NoiseOnly: the points do not turn with the robot, h still follows local x
  c.yaw = YawAlignment::NoiseOnly;
  sample_elevation_map(h, c, p, out);
  CHECK(out(10 * 7 + 3) == doctest::Approx(0.9).epsilon(1e-5));
  // with the robot's yaw, local x is world y: h = world x = -local y
  c.yaw = YawAlignment::RobotYawPlusNoise;
  sample_elevation_map(h, c, p, out);
  for (Index ix = 0; ix < 11; ++ix)
    for (Index iy = 0; iy < 7; ++iy)
      CHECK(out(ix * 7 + iy) == doctest::Approx(-(-0.3 + 0.1 * iy)).epsilon(1e-4));
  // yaw noise alone turns the NoiseOnly map the same way
  c.yaw = YawAlignment::NoiseOnly;
  p.yaw = 0.0;
  p.yaw_noise = kHalfPi;
  sample_elevation_map(h, c, p, out);
  CHECK(out(0 * 7 + 0) == doctest::Approx(0.3).epsilon(1e-4));
  // an xy offset shifts every point
  p.yaw_noise = 0.0;
  p.offset_x = 0.05;
  sample_elevation_map(h, c, p, out);
  CHECK(out(0) == doctest::Approx(-0.05).epsilon(1e-4));
}

TEST_CASE("elevation map: the relative frame clips") {
  const Heightfield h = plane(0.0, 0.0);
  ElevationMapConfig c;
  c.frame = HeightFrame::RelativeToBase;
  MapPose p;
  p.z = 0.8;
  Vector<float> out(c.size());
  sample_elevation_map(h, c, p, out);
  CHECK(out(5) == doctest::Approx(0.3));  // 0.8 - 0.5 - 0
  p.z = 3.0;
  sample_elevation_map(h, c, p, out);
  CHECK(out(5) == doctest::Approx(1.0));  // clipped
  CHECK(validate(c).ok());
  c.dx = 0;
  CHECK_FALSE(validate(c).ok());
}

TEST_CASE("elevation map: the stepped bilinear sampler equals the per-point read-out") {
  // rough ground with an edge, both frames, turned maps, offsets and points off the grid
  Heightfield h = make_heightfield(120, 90, 0.05, -1.0, -0.5);
  for (Index i = 0; i < h.nx(); ++i)
    for (Index j = 0; j < h.ny(); ++j)
      h.heights(i, j) = static_cast<float>(0.03 * std::sin(1.7 * i + 0.3 * j) + (i > 60 ? 0.2 : 0.0));
  for (HeightFrame frame : {HeightFrame::Absolute, HeightFrame::RelativeToBase})
    for (double yaw : {0.0, 0.4, -2.9})
      for (double x : {0.3, 2.2, 5.9, -3.0}) {  // (the last two: points beyond the grid)
        ElevationMapConfig c;
        c.frame = frame;
        c.yaw = YawAlignment::RobotYawPlusNoise;
        MapPose p;
        p.x = x;
        p.y = 1.2;
        p.z = 0.8;
        p.yaw = yaw;
        p.yaw_noise = 0.05;
        p.offset_x = 0.013;
        p.offset_y = -0.021;
        Vector<float> a(c.size()), b(c.size());
        sample_elevation_map_with([&](double wx, double wy) { return height_bilinear(h, wx, wy); }, c, p, a);
        sample_elevation_map_bilinear(h, c, p, b);
        INFO("yaw " << yaw << ", x " << x);
        CHECK((a - b).cwiseAbs().maxCoeff() <= 1e-6f);
        CHECK(a.cwiseAbs().maxCoeff() > 0.0f);
      }
  // a non-finite pose reads the first cell, as the per-point read-out does
  ElevationMapConfig c;
  MapPose bad;
  bad.x = std::nan("");
  Vector<float> a(c.size()), b(c.size());
  sample_elevation_map_with([&](double wx, double wy) { return height_bilinear(h, wx, wy); }, c, bad, a);
  sample_elevation_map_bilinear(h, c, bad, b);
  CHECK(a == b);
  CHECK(b.allFinite());
  // other map sizes (blocks of the fast path: 1 point, a partial block, several) and NaN and
  // infinite cells, which read as the per-point read-out reads them, in both frames
  Heightfield g = h;
  g.heights(32, 26) = std::numeric_limits<float>::quiet_NaN();
  g.heights(36, 26) = std::numeric_limits<float>::infinity();
  g.heights(40, 25) = -std::numeric_limits<float>::infinity();
  for (HeightFrame frame : {HeightFrame::Absolute, HeightFrame::RelativeToBase})
    for (Index rows : {1, 5, 33})
      for (Index cols : {1, 7, 21}) {
        ElevationMapConfig m;
        m.frame = frame;
        m.rows = rows;
        m.cols = cols;
        m.dx = m.dy = 0.037;  // (no point on a cell boundary, where an infinite cell times weight 0 is NaN)
        MapPose q;
        q.x = 0.1;
        q.y = 0.85;
        q.z = 0.7;
        q.yaw = 0.3;
        Vector<float> u(m.size()), w(m.size());
        sample_elevation_map_with([&](double wx, double wy) { return height_bilinear(g, wx, wy); }, m, q, u);
        sample_elevation_map_bilinear(g, m, q, w);
        int nonfinite = 0;  // points that read a NaN or infinite cell
        sample_elevation_map_with([&](double wx, double wy) {
          const float z = height_bilinear(g, wx, wy);
          nonfinite += std::isfinite(z) ? 0 : 1;
          return z;
        }, m, q, u);
        if (rows * cols >= 33 * 7) CHECK(nonfinite > 0);
        INFO(rows << " x " << cols);
        CHECK((u - w).cwiseAbs().maxCoeff() <= 1e-6f);
        CHECK(w.allFinite());
      }
}
