// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/reward/reward_set.hpp"
#include "cmoe/reward/terms.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

using namespace cmoe;

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

namespace {
const RobotDescription& g1() {
  static const RobotDescription r = g1_description();
  return r;
}
RobotState standing() {
  RobotState s = RobotState::zeros(12);
  for (Index i = 0; i < 12; ++i) s.q(i) = g1().joints[static_cast<std::size_t>(i)].default_position;
  return s;
}
double term(RewardTerm t, const RobotState& s) { return reward_term(t, s, g1(), RewardParams{}); }
}  // namespace

TEST_CASE("velocity, yaw, base-motion and orientation terms") {
  RobotState s = standing();
  s.command = {0.8, 0.2, 0.0};
  s.base_lin_vel = {0.5, 0.0, 0.3};
  // |c - v|^2 = 0.09 + 0.04 = 0.13; exp(-0.13 / 0.25)
  CHECK(term(RewardTerm::TrackingLinVel, s) == doctest::Approx(std::exp(-0.52)));
  s.heading_command = 3.0;
  s.heading = -3.0;  // 6 rad apart = -0.2832 wrapped
  CHECK(term(RewardTerm::TrackingYaw, s) == doctest::Approx(std::exp(-(2 * M_PI - 6.0))));
  CHECK(term(RewardTerm::LinVelZ, s) == doctest::Approx(0.09));
  s.base_ang_vel = {0.1, -0.2, 5.0};
  CHECK(term(RewardTerm::AngVelXY, s) == doctest::Approx(0.05));
  s.projected_gravity = {0.1, 0.2, -0.97};
  CHECK(term(RewardTerm::Orientation, s) == doctest::Approx(0.05));
}

TEST_CASE("base height uses the feet in contact") {
  RobotState s = standing();
  s.base_position = {0, 0, 0.80};
  s.feet[0].position = {0, 0.1, 0.05};
  s.feet[1].position = {0, -0.1, 0.15};
  s.feet[0].contact_filtered = true;  // only the left foot is down
  // h = 0.80 - (0.05 - 0.035) = 0.785; (0.785 - 0.75)^2
  CHECK(measured_base_height(s, g1()) == doctest::Approx(0.785));
  CHECK(term(RewardTerm::BaseHeight, s) == doctest::Approx(0.035 * 0.035));
  s.feet[0].contact_filtered = false;  // none: the mean of both, 0.10
  CHECK(measured_base_height(s, g1()) == doctest::Approx(0.80 - (0.10 - 0.035)));
}

TEST_CASE("contact terms: stumble, collision, lateral distance, air time, parallel soles, edge") {
  RobotState s = standing();
  s.feet[0].contact_force = {3.0, 4.0, 1.0};  // |F_xy| = 5 > 3 |F_z| = 3
  CHECK(term(RewardTerm::FeetStumble, s) == 1.0);
  s.feet[0].contact_force = {3.0, 4.0, 2.0};  // 5 < 6
  CHECK(term(RewardTerm::FeetStumble, s) == 0.0);
  s.penalised_contact_forces = {0.05, 0.2, 30.0};
  CHECK(term(RewardTerm::Collision, s) == 2.0);
  s.feet[0].position_base = {0, 0.12, -0.7};
  s.feet[1].position_base = {0, -0.08, -0.7};  // 0.20 apart: 0.20 - 0.18
  CHECK(term(RewardTerm::FeetLateralDistance, s) == doctest::Approx(0.02));
  s.feet[1].position_base.y() = -0.20;  // 0.32 apart: capped at 0.06
  CHECK(term(RewardTerm::FeetLateralDistance, s) == doctest::Approx(0.06));
  s.feet[1].position_base.y() = 0.02;  // 0.10 apart: -0.08, no lower clamp
  CHECK(term(RewardTerm::FeetLateralDistance, s) == doctest::Approx(-0.08));
  s.feet[0].air_time = 0.7;
  s.feet[0].first_contact = true;
  s.feet[1].air_time = 0.3;  // not a first contact: not counted
  CHECK(term(RewardTerm::FeetAirTime, s) == doctest::Approx(0.2));
  s.feet[0].sole_heights = {0.0, 0.0, 0.02, 0.02};  // unbiased variance 0.0004 / 3
  s.feet[1].sole_heights = {0.01, 0.01, 0.01, 0.01};
  CHECK(term(RewardTerm::FeetGroundParallel, s) == doctest::Approx(0.0004 / 3.0));
  s.feet[0].contact_filtered = s.feet[0].at_edge = true;
  s.feet[1].at_edge = true;  // in the air: not counted
  CHECK(term(RewardTerm::FeetEdge, s) == 1.0);
}

TEST_CASE("air-time bookkeeping follows the authors' order") {
  RobotState s = standing();
  s.feet[0].air_time = 0.4;
  s.feet[0].contact_filtered = true;  // lands now
  s.feet[1].contact_filtered = true;  // has been standing
  feet_air_time_begin(s, 0.02);
  CHECK(s.feet[0].first_contact);
  CHECK_FALSE(s.feet[1].first_contact);
  CHECK(term(RewardTerm::FeetAirTime, s) == doctest::Approx(0.42 - 0.5));
  feet_air_time_end(s);
  CHECK(s.feet[0].air_time == 0.0);
}

TEST_CASE("joint terms: hip error, acceleration, velocity, torque, action rate, limits") {
  RobotState s = standing();
  s.q(1) += 0.1;  // left hip roll
  s.q(8) -= 0.2;  // right hip yaw
  s.q(0) += 0.5;  // hip pitch: not a hip roll/yaw joint
  CHECK(term(RewardTerm::HipDofError, s) == doctest::Approx(0.01 + 0.04));
  // the joint sets found once give the same term as reading the names
  const RewardJointSets js = reward_joint_sets(g1());
  CHECK(js.hip_roll_yaw == std::vector<Index>{1, 2, 7, 8});
  CHECK(reward_term(RewardTerm::HipDofError, s, g1(), RewardParams{}, &js) == doctest::Approx(0.01 + 0.04));
  RobotDescription renamed = g1();
  renamed.joints[0].name = "l_hip_yaw";  // now a yaw joint by name; joint 1 no longer one
  renamed.joints[1].name = "l_hip_rol";
  const RewardJointSets jr = reward_joint_sets(renamed);
  CHECK(jr.hip_roll_yaw == std::vector<Index>{0, 2, 7, 8});
  CHECK(reward_term(RewardTerm::HipDofError, s, renamed, RewardParams{}, &jr) ==
        doctest::Approx(reward_term(RewardTerm::HipDofError, s, renamed, RewardParams{})));
  CHECK(reward_term(RewardTerm::HipDofError, s, renamed, RewardParams{}) == doctest::Approx(0.25 + 0.04));
  s.qd(3) = 1.0;
  s.last_qd(3) = 0.9;  // (0.9 - 1.0) / 0.02 = -5
  CHECK(term(RewardTerm::DofAcc, s) == doctest::Approx(25.0));
  CHECK(term(RewardTerm::DofVel, s) == doctest::Approx(1.0));
  s.tau(2) = 3.0;
  s.tau(9) = -4.0;
  CHECK(term(RewardTerm::Torques, s) == doctest::Approx(25.0));
  s.action(0) = 1.0;
  s.last_action(0) = 0.5;
  s.action(5) = -1.0;
  CHECK(term(RewardTerm::ActionRate, s) == doctest::Approx(0.25 + 1.0));
  // knee range [-0.087, 2.880]: soft limits mid 1.3965 +- 0.9 x 1.4835 = [0.06135, 2.73165]
  RobotState l = standing();
  l.q(3) = 2.8;
  CHECK(term(RewardTerm::DofPosLimits, l) == doctest::Approx(2.8 - 2.73165).epsilon(1e-9));
  l.q(3) = 0.0;
  CHECK(term(RewardTerm::DofPosLimits, l) == doctest::Approx(0.06135).epsilon(1e-9));
  l.qd(0) = 32.5;   // 0.5 over the 32 rad/s limit
  l.qd(1) = -25.0;  // 5 over 20: clipped at 1
  CHECK(term(RewardTerm::DofVelLimits, l) == doctest::Approx(1.5));
  l.tau(4) = -60.0;  // 10 over 50 N m
  CHECK(term(RewardTerm::TorqueLimits, l) == doctest::Approx(10.0));
}

TEST_CASE("the reward set: the paper's weights times dt, conditional feet edge, breakdown") {
  const RewardSet set = paper_reward_set();
  REQUIRE(validate(set).ok());
  // the paper's reward table, term by term
  const std::pair<RewardTerm, double> table[] = {
      {RewardTerm::TrackingLinVel, 2.0}, {RewardTerm::TrackingYaw, 2.0}, {RewardTerm::LinVelZ, -1.0},
      {RewardTerm::AngVelXY, -0.05}, {RewardTerm::Orientation, -2.0}, {RewardTerm::BaseHeight, -15.0},
      {RewardTerm::FeetStumble, -1.0}, {RewardTerm::Collision, -15.0},
      {RewardTerm::FeetLateralDistance, 0.8}, {RewardTerm::FeetAirTime, 1.0},
      {RewardTerm::FeetGroundParallel, -0.02}, {RewardTerm::HipDofError, -0.5},
      {RewardTerm::DofAcc, -2.5e-7}, {RewardTerm::DofVel, -5.0e-4}, {RewardTerm::Torques, -1.0e-5},
      {RewardTerm::ActionRate, -0.3}, {RewardTerm::DofPosLimits, -2.0}, {RewardTerm::DofVelLimits, -1.0},
      {RewardTerm::TorqueLimits, -1.0}, {RewardTerm::FeetEdge, -1.0}};
  for (const auto& entry : table) {  // no structured binding: clang 14 cannot capture one in INFO
    INFO(std::string(to_string(entry.first)));
    CHECK(set.weight(entry.first) == entry.second);
  }
  RobotState s = standing();
  s.base_position = {0, 0, 0.75 + 0.035};
  s.command = {0.5, 0, 0};
  s.base_lin_vel = {0.5, 0, 0.1};
  s.feet[0].contact_filtered = s.feet[0].at_edge = true;
  s.terrain_type = static_cast<int>(TerrainType::Gap);
  s.terrain_level = 5;
  const RewardBreakdown b = compute_reward(set, s, g1());
  CHECK(b.term(RewardTerm::TrackingLinVel) == doctest::Approx(2.0 * 0.02 * 1.0));
  CHECK(b.term(RewardTerm::LinVelZ) == doctest::Approx(-1.0 * 0.02 * 0.01));
  CHECK(b.term(RewardTerm::FeetEdge) == doctest::Approx(-1.0 * 0.02));
  double sum = 0;
  for (double v : b.terms) sum += v;
  CHECK(b.total == doctest::Approx(sum));
  // the authors' rule: off below level 4 and on stairs / discrete
  RobotState low = s;
  low.terrain_level = 3;
  CHECK(compute_reward(set, low, g1()).term(RewardTerm::FeetEdge) == 0.0);
  RobotState stairs = s;
  stairs.terrain_type = static_cast<int>(TerrainType::StairsUp);
  CHECK(compute_reward(set, stairs, g1()).term(RewardTerm::FeetEdge) == 0.0);
  // the paper's rule: hurdle and gap only, at any level
  RewardSet paper = set;
  paper.feet_edge_rule = FeetEdgeRule::HurdleGap;
  CHECK(compute_reward(paper, low, g1()).term(RewardTerm::FeetEdge) != 0.0);
  RobotState slope = s;
  slope.terrain_type = static_cast<int>(TerrainType::Slope);
  CHECK(compute_reward(paper, slope, g1()).term(RewardTerm::FeetEdge) == 0.0);
  // a term switched off contributes nothing
  RewardSet off = set;
  off.weight(RewardTerm::TrackingLinVel) = 0.0;
  CHECK(compute_reward(off, s, g1()).term(RewardTerm::TrackingLinVel) == 0.0);
  // only_positive clips a negative total
  RewardSet pos = set;
  pos.only_positive = true;
  RobotState bad = s;
  bad.tau.setConstant(200.0);
  CHECK(compute_reward(pos, bad, g1()).total == 0.0);
  CHECK(compute_reward(set, bad, g1()).total < 0.0);
}
