// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/robot/description.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <string>
#include <vector>

using namespace cmoe;

TEST_CASE("the G1 description holds the authors' values in URDF order") {
  const RobotDescription g1 = g1_description();
  REQUIRE(validate(g1).ok());
  REQUIRE(g1.n_joints() == 12);
  CHECK(g1.joints[0].name == "left_hip_pitch_joint");
  CHECK(g1.joints[3].name == "left_knee_joint");
  CHECK(g1.joints[11].name == "right_ankle_roll_joint");
  // defaults [-0.1, 0, 0, 0.3, -0.2, 0] per leg; kp / kd; limits (reference values)
  const double q0[] = {-0.1, 0, 0, 0.3, -0.2, 0};
  const double kp[] = {100, 100, 100, 150, 40, 40};
  const double kd[] = {2, 2, 2, 4, 2, 2};
  const double effort[] = {88, 139, 88, 139, 50, 50};
  const double vel[] = {32, 20, 32, 20, 37, 37};
  for (int leg = 0; leg < 2; ++leg)
    for (int k = 0; k < 6; ++k) {
      const JointSpec& j = g1.joints[static_cast<std::size_t>(6 * leg + k)];
      INFO(j.name);
      CHECK(j.default_position == q0[k]);
      CHECK(j.kp == kp[k]);
      CHECK(j.kd == kd[k]);
      CHECK(j.effort_limit == effort[k]);
      CHECK(j.velocity_limit == vel[k]);
    }
  // hip roll is mirrored on the right
  CHECK(g1.joints[1].lower == doctest::Approx(-0.524));
  CHECK(g1.joints[7].upper == doctest::Approx(0.524));
  CHECK(g1.joints[7].lower == doctest::Approx(-2.967));
  CHECK(g1.policy_dt() == doctest::Approx(0.02));
  CHECK(g1.action_scale == 0.25);
  REQUIRE(g1.feet.size() == 2);
  CHECK(g1.feet[0].sole_points.size() == 4);
  CHECK(g1.index_of("right_knee_joint") == 9);
  CHECK(g1.index_of("nose") == -1);
}

TEST_CASE("description validation names the bad joint") {
  RobotDescription r = g1_description();
  r.joints[4].lower = 1.0;  // above its upper limit
  Status s = validate(r);
  REQUIRE_FALSE(s.ok());
  CHECK(s.error().message().find("left_ankle_pitch_joint") != std::string::npos);
  r = g1_description();
  r.joints[5].name = r.joints[2].name;
  s = validate(r);
  REQUIRE_FALSE(s.ok());
  CHECK(s.error().message().find("repeated") != std::string::npos);
  r = g1_description();
  r.joints[3].default_position = 5.0;
  CHECK_FALSE(validate(r).ok());
  r = g1_description();
  r.decimation = 0;
  CHECK_FALSE(validate(r).ok());
}

TEST_CASE("joint remapping by name round-trips and refuses bad lists") {
  const std::vector<std::string> policy = g1_description().joint_names();
  std::vector<std::string> sim = policy;  // a simulator listing the joints alphabetically
  std::sort(sim.begin(), sim.end());
  auto r = make_joint_remap(sim, policy);
  REQUIRE(r.ok());
  const JointRemap& m = r.value();
  // values tagged by the joint's policy index travel to the right places
  Vector<double> in_sim(12), in_policy(12), back(12);
  for (std::size_t i = 0; i < sim.size(); ++i)
    in_sim(static_cast<Index>(i)) = double(std::find(policy.begin(), policy.end(), sim[i]) - policy.begin());
  m.apply(in_sim, in_policy);
  for (Index i = 0; i < 12; ++i) CHECK(in_policy(i) == double(i));
  m.invert(in_policy, back);
  CHECK(back == in_sim);
  // unknown, missing and repeated names
  std::vector<std::string> bad = sim;
  bad[3] = "left_elbow_joint";
  auto e1 = make_joint_remap(bad, policy);
  REQUIRE_FALSE(e1.ok());
  CHECK(e1.error().message().find("unknown") != std::string::npos);
  std::vector<std::string> shorter(policy.begin(), policy.end() - 1);
  auto e2 = make_joint_remap(sim, shorter);
  REQUIRE_FALSE(e2.ok());
  CHECK(e2.error().message().find("missing") != std::string::npos);
  std::vector<std::string> twice = policy;
  twice[0] = twice[1];
  auto e3 = make_joint_remap(twice, policy);
  REQUIRE_FALSE(e3.ok());
  CHECK(e3.error().message().find("repeated") != std::string::npos);
}
