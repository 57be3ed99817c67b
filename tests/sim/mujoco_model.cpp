// SPDX-License-Identifier: BSD-3-Clause
// The MJCF writer and the heightfield's MuJoCo scaling (no MuJoCo needed): placement and data
// by hand, bad configs and robots refused with the field named.

#include "cmoe/sim/mujoco_model.hpp"

#include <doctest/doctest.h>

#include <string>

using namespace cmoe;

TEST_CASE("the heightfield's MuJoCo placement and data, by hand") {
  Heightfield h = make_heightfield(5, 3, 0.1, -1.0, 2.0);  // x in [-1, -0.6], y in [2, 2.2]
  h.heights(0, 0) = -0.2f;
  h.heights(4, 2) = 0.3f;
  h.heights(2, 1) = 0.05f;
  const MujocoHfield f = mujoco_hfield(h, 0.7);
  CHECK(f.ncol == 5);  // MuJoCo's columns run along x
  CHECK(f.nrow == 3);
  CHECK(f.radius_x == doctest::Approx(0.2));
  CHECK(f.radius_y == doctest::Approx(0.1));
  CHECK(f.x == doctest::Approx(-0.8));
  CHECK(f.y == doctest::Approx(2.1));
  CHECK(f.z == doctest::Approx(-0.2));
  CHECK(f.elevation == doctest::Approx(0.5));
  CHECK(f.base == doctest::Approx(0.7));
  const std::vector<float> d = mujoco_hfield_data(h, f);
  REQUIRE(d.size() == 15);
  CHECK(d[0] == doctest::Approx(0.0));           // row 0 (y = 2.0), column 0
  CHECK(d[2 * 5 + 4] == doctest::Approx(1.0));   // row 2, column 4: the highest cell
  CHECK(d[1 * 5 + 2] == doctest::Approx(0.5));   // (0.05 + 0.2) / 0.5
  CHECK(d[1] == doctest::Approx(0.4));           // the 0 m cells: 0.2 / 0.5
  // a flat field gets a small positive elevation and zero data
  const MujocoHfield flat = mujoco_hfield(make_heightfield(4, 4, 0.05));
  CHECK(flat.elevation > 0);
  for (float v : mujoco_hfield_data(make_heightfield(4, 4, 0.05), flat)) CHECK(v == 0.0f);
}

TEST_CASE("the MJCF writer names every joint and refuses what it cannot build") {
  const RobotDescription r = g1_description();
  const LegGeometry g = LegGeometry::from(r);
  Result<std::string> x = g1_legs_mjcf(r, g, MujocoModelConfig{}, nullptr);
  REQUIRE(x);
  for (const JointSpec& j : r.joints) CHECK(x.value().find("name=\"" + j.name + "\"") != std::string::npos);
  CHECK(x.value().find("type=\"plane\"") != std::string::npos);
  const Heightfield h = make_heightfield(6, 4, 0.05);
  Result<std::string> xh = g1_legs_mjcf(r, g, MujocoModelConfig{}, &h);
  REQUIRE(xh);
  CHECK(xh.value().find("nrow=\"4\" ncol=\"6\"") != std::string::npos);
  // bad configs and robots
  MujocoModelConfig c;
  c.timestep = 0.0;
  Result<std::string> e = g1_legs_mjcf(r, g, c, nullptr);
  REQUIRE_FALSE(e);
  CHECK(e.error().message().find("timestep") != std::string::npos);
  c = MujocoModelConfig{};
  c.sole_radius = -1;
  CHECK_FALSE(g1_legs_mjcf(r, g, c, nullptr));
  RobotDescription shorter = r;
  shorter.joints.pop_back();
  CHECK_FALSE(g1_legs_mjcf(shorter, g, MujocoModelConfig{}, nullptr));
  RobotDescription swapped = r;
  std::swap(swapped.joints[0], swapped.joints[3]);
  Result<std::string> es = g1_legs_mjcf(swapped, g, MujocoModelConfig{}, nullptr);
  REQUIRE_FALSE(es);
  CHECK(es.error().message().find("joints[0]") != std::string::npos);
  RobotDescription light = r;
  light.mass = 10.0;  // less than the legs
  CHECK_FALSE(g1_legs_mjcf(light, g, MujocoModelConfig{}, nullptr));
  Heightfield nan = make_heightfield(4, 4, 0.05);
  nan.heights(1, 1) = std::nanf("");
  CHECK_FALSE(g1_legs_mjcf(r, g, MujocoModelConfig{}, &nan));
}
