// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/robot/robot_state.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace cmoe;

TEST_CASE("projected gravity and yaw from (w, x, y, z) quaternions") {
  const Eigen::Vector3d g0 = projected_gravity_wxyz(Eigen::Vector4d(1, 0, 0, 0));
  CHECK(g0.isApprox(Eigen::Vector3d(0, 0, -1)));
  // rolled 90 degrees about x: the base's y axis points down, gravity is seen along -y
  const double h = std::sqrt(0.5);
  const Eigen::Vector3d g1 = projected_gravity_wxyz(Eigen::Vector4d(h, h, 0, 0));
  CHECK(g1.isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
  // pitched nose-down by 0.3 rad about y: seen from the base, gravity gains +x sin(0.3)
  const double a = 0.3;
  const Eigen::Vector3d g2 = projected_gravity_wxyz(Eigen::Vector4d(std::cos(a / 2), 0, std::sin(a / 2), 0));
  CHECK(g2.x() == doctest::Approx(std::sin(a)));
  CHECK(g2.z() == doctest::Approx(-std::cos(a)));
  // yaw of a rotation about z, also when not normalised
  CHECK(yaw_wxyz(Eigen::Vector4d(2 * std::cos(0.6), 0, 0, 2 * std::sin(0.6))) == doctest::Approx(1.2));
  CHECK(yaw_wxyz(Eigen::Vector4d(0, 0, 0, 0)) == 0.0);  // degenerate: identity
}

TEST_CASE("a zero robot state is sized for the robot") {
  const RobotState s = RobotState::zeros(12);
  CHECK(s.q.size() == 12);
  CHECK(s.last_action.size() == 12);
  REQUIRE(s.feet.size() == 2);
  CHECK(s.feet[1].sole_heights.size() == 4);
  CHECK(s.projected_gravity.isApprox(Eigen::Vector3d(0, 0, -1)));
}
