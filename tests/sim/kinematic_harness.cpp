// SPDX-License-Identifier: BSD-3-Clause
// The kinematic harness: leg kinematics against hand geometry and their own inverse, the
// invariants (standing height, pinned feet, determinism), the behaviours that make it
// credible (lifting a foot, tripping on a face, tipping under a push), and the adapter checks
// any adapter runs.

#include "cmoe/sim/adapter_checks.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/leg_kinematics.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "cmoe/terrain/generators.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <memory>

using namespace cmoe;

namespace {

// the PD command holding `q` (policy order = the harness's order), with gravity's load added
JointCommand hold(const KinematicHarness& h, const Vector<double>& q, bool compensate = true) {
  const RobotDescription& r = h.config().robot;
  JointCommand c = JointCommand::zeros(12);
  std::array<double, 12> load{};
  if (compensate) h.gravity_load(load);
  for (Index i = 0; i < 12; ++i) {
    const JointSpec& j = r.joints[static_cast<std::size_t>(i)];
    c.q(i) = q(i) + load[static_cast<std::size_t>(i)] / j.kp;
    c.kp(i) = j.kp;
    c.kd(i) = j.kd;
  }
  return c;
}

Vector<double> default_pose(const RobotDescription& r) {
  Vector<double> q(12);
  for (Index i = 0; i < 12; ++i) q(i) = r.joints[static_cast<std::size_t>(i)].default_position;
  return q;
}

// a flat heightfield 6 m x 3 m (origin at 0, 0) with a block of `height` from x0 to x1
std::shared_ptr<Heightfield> block_terrain(double x0, double x1, double height) {
  auto h = std::make_shared<Heightfield>(make_heightfield(120, 60, 0.05));
  for (Index i = 0; i < h->nx(); ++i) {
    const double x = (static_cast<double>(i) + 0.5) * 0.05;
    if (x >= x0 && x < x1) h->heights.row(i).setConstant(static_cast<float>(height));
  }
  return h;
}

}  // namespace

TEST_CASE("leg forward kinematics: the zero pose is a straight leg of the stated lengths") {
  LegGeometry g;
  LegFrames f;
  const double q[6] = {0, 0, 0, 0, 0, 0};
  leg_forward_kinematics(g, +1, q, f);
  CHECK(f.foot.x() == doctest::Approx(0.0));
  CHECK(f.foot.y() == doctest::Approx(0.0645));
  CHECK(f.foot.z() == doctest::Approx(-(0.1027 + 0.0353 + 0.306 + 0.300 + 0.018)));
  // the zero pose stands 0.792 m above the sole (the G1 URDF)
  CHECK(-f.sole[0].z() == doctest::Approx(0.792).epsilon(1e-3));
  // right leg mirrors in y
  leg_forward_kinematics(g, -1, q, f);
  CHECK(f.foot.y() == doctest::Approx(-0.0645));
}

TEST_CASE("leg forward kinematics: joint senses as documented") {
  LegGeometry g;
  LegFrames f0, f;
  const double z[6] = {0, 0, 0, 0, 0, 0};
  leg_forward_kinematics(g, +1, z, f0);
  const double pitch[6] = {0.3, 0, 0, 0, 0, 0};  // positive hip pitch swings the foot back
  leg_forward_kinematics(g, +1, pitch, f);
  CHECK(f.foot.x() < f0.foot.x() - 0.1);
  const double roll[6] = {0, 0.2, 0, 0, 0, 0};  // positive roll moves the foot to +y
  leg_forward_kinematics(g, +1, roll, f);
  CHECK(f.foot.y() > f0.foot.y() + 0.05);
  const double knee[6] = {0, 0, 0, 0.5, 0, 0};  // a folded knee raises the foot, shank behind
  leg_forward_kinematics(g, +1, knee, f);
  CHECK(f.foot.z() > f0.foot.z() + 0.02);
  CHECK(f.ankle.x() < f.knee.x());
  // joint axes: hip pitch y, hip roll x, hip yaw z at the zero pose
  CHECK((f0.joint_axis[0] - Eigen::Vector3d::UnitY()).norm() < 1e-12);
  CHECK((f0.joint_axis[1] - Eigen::Vector3d::UnitX()).norm() < 1e-12);
  CHECK((f0.joint_axis[2] - Eigen::Vector3d::UnitZ()).norm() < 1e-12);
}

TEST_CASE("rotation_log gives AngleAxisd's rotation vector, small angles and near pi included") {
  Rng rng(11);
  int n = 0;
  for (double angle : {0.0, 1e-12, 1e-6, 1e-3, 0.05, 0.0998, 0.1002, 0.5, 1.5, 3.0, 3.1, 3.14159}) {
    for (int k = 0; k < 20; ++k) {
      Eigen::Vector3d axis(rng.normal(), rng.normal(), rng.normal());
      axis.normalize();
      const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
      const Eigen::Vector3d got = detail::rotation_log(R);
      const Eigen::AngleAxisd ref(R);
      const Eigen::Vector3d want = ref.axis() * ref.angle();
      // (at pi, v and -v are the same rotation)
      const double err = std::min((got - want).norm(), angle > 3.1 ? (got + want).norm() : 1e9);
      CHECK_MESSAGE(err <= 1e-12 * std::max(1.0, angle) + 1e-15, "angle ", angle, " error ", err);
      CHECK(std::abs(got.norm() - angle) <= 1e-9);
      ++n;
    }
  }
  CHECK(n == 240);
}

TEST_CASE("leg inverse kinematics returns to the forward kinematics' foot pose") {
  LegGeometry g;
  Rng rng(5);
  for (int trial = 0; trial < 50; ++trial) {
    const int side = trial % 2 == 0 ? 1 : -1;
    double q[6] = {rng.uniform(-0.8, 0.3), rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1),
                   rng.uniform(0.2, 1.4), rng.uniform(-0.5, 0.3), rng.uniform(-0.1, 0.1)};
    q[1] *= side;
    LegFrames f;
    leg_forward_kinematics(g, side, q, f);
    const Eigen::Matrix3d& R = f.foot_rotation;
    // R = R_y(pitch) R_x(roll) when yaw is small; recover them and solve
    const double pitch = std::atan2(-R(2, 0), R(0, 0)), roll = std::atan2(R(2, 1), R(2, 2));
    double qi[6];
    leg_inverse_kinematics(g, side, f.foot, pitch, roll, qi, 20);
    LegFrames fi;
    leg_forward_kinematics(g, side, qi, fi);
    INFO("trial " << trial);
    CHECK((fi.foot - f.foot).norm() < 1e-6);
  }
}

TEST_CASE("the default pose stands at about 0.78 m, level, on both feet") {
  KinematicHarness h;
  const BasePose p = h.base_pose();
  CHECK(p.position.z() == doctest::Approx(0.784).epsilon(0.01));
  CHECK((projected_gravity_wxyz(p.quat_wxyz) - Eigen::Vector3d(0, 0, -1)).norm() < 1e-9);
  CHECK(h.double_support());
  CHECK(h.foot(0).contact);
  CHECK(h.foot(1).contact);
  // the sole rests on the ground
  for (Index k = 0; k < 2; ++k)
    for (const auto& s : h.foot(k).sole_points) CHECK(s.z() == doctest::Approx(0.0).epsilon(1e-9));
}

TEST_CASE("standing on one leg: the foot lifts and lands, the stance foot does not move") {
  KinematicHarness h;
  const Vector<double> q0 = default_pose(h.config().robot);
  const Eigen::Vector3d left_before = h.foot(0).position;
  double max_left_move = 0, max_tilt = 0;
  bool single_support = false;
  Eigen::Vector3d left_single = Eigen::Vector3d::Zero();
  bool have_single = false;
  int landed_at = -1;  // the physics step after which the right foot was down again
  CHECK(h.pin_age(0) >= 1e9);  // (both feet laid flat at the reset)
  for (int t = 0; t < 150; ++t) {
    const double u = t < 25 ? 0.0 : (t < 75 ? (t - 25) / 50.0 : (t < 125 ? (125 - t) / 50.0 : 0.0));
    Vector<double> q = q0;
    q(6) -= 0.4 * u;  // right hip pitch
    q(9) += 0.8 * u;  // right knee
    q(10) -= 0.4 * u;  // right ankle pitch
    h.set_joint_command(hold(h, q));
    for (int k = 0; k < 4; ++k) {
      h.step();
      if (single_support && landed_at < 0 && h.foot(1).contact) landed_at = 4 * t + k;
      CHECK(h.blend_weight() >= 0.0);
      CHECK(h.blend_weight() <= 1.0);
    }
    if (!h.foot(1).contact) CHECK(h.pin_age(1) == 0.0);  // not pinned
    single_support = single_support || !h.foot(1).contact;
    max_left_move = std::max(max_left_move, (h.foot(0).position - left_before).norm());
    if (!h.foot(1).contact) {  // on one foot that foot is pinned exactly
      if (!have_single) left_single = h.foot(0).position;
      have_single = true;
      CHECK((h.foot(0).position - left_single).norm() < 1e-9);
    }
    max_tilt = std::max(max_tilt, h.tip_angle());
  }
  CHECK(single_support);
  CHECK(h.events().lift_offs >= 1);
  CHECK(h.events().touchdowns >= 1);
  CHECK(h.foot(1).contact);  // back down
  // the landed foot's pin is as old as the time since it landed
  REQUIRE(landed_at >= 0);
  CHECK(h.pin_age(1) == doctest::Approx((4 * 150 - 1 - landed_at) * h.physics_dt()).epsilon(1e-6));
  CHECK(h.pin_age(0) >= 1e9);  // the stance foot never lifted
  CHECK(max_left_move < 0.02);  // double support's blend slides it a little at most
  CHECK(max_tilt < 0.05);       // on one leg within the support
  CHECK(h.illegal_contacts() == 0);
}

TEST_CASE("a swing foot driven into a 0.2 m face trips, clearing it does not") {
  auto trial = [](double lift) {
    KinematicHarness h;
    REQUIRE(h.set_terrain(block_terrain(0.25, 0.45, 0.2)).ok());
    ResetSpec rs;
    rs.x = 0.1;
    rs.y = 1.5;
    h.reset(rs);
    const Vector<double> q0 = default_pose(h.config().robot);
    bool trip = false;
    for (int t = 0; t < 80; ++t) {
      const double up = std::min(1.0, t / 20.0), u = std::clamp((t - 25) / 30.0, 0.0, 1.0);
      Vector<double> q = q0;
      q(9) += lift * up;                // lift: fold the right knee and thigh
      q(6) -= 0.5 * lift * up + 0.5 * u;  // then swing the right thigh forward
      h.set_joint_command(hold(h, q));
      for (int k = 0; k < 4; ++k) h.step();
      trip = trip || h.illegal_contacts() > 0;
    }
    return std::make_pair(trip, h.events().stumbles);
  };
  const auto low = trial(0.3);   // a few cm of clearance: into the face
  const auto high = trial(1.6);  // the foot well above the block
  CHECK(low.first);
  CHECK(low.second > 0);
  CHECK_FALSE(high.first);
}

TEST_CASE("a strong push tips the robot over, a light one it recovers from") {
  auto push = [](double dv) {
    KinematicHarness h;
    const Vector<double> q0 = default_pose(h.config().robot);
    double worst = 0;
    for (int t = 0; t < 100; ++t) {
      h.set_joint_command(hold(h, q0));
      for (int k = 0; k < 4; ++k) {
        if (t == 10 && k == 0) h.apply_base_force(Eigen::Vector3d(h.mass() * dv / h.physics_dt(), 0, 0));
        h.step();
      }
      worst = std::max(worst, h.tip_angle());
    }
    return std::make_pair(worst, h.tip_angle());
  };
  const auto light = push(0.05), strong = push(1.0);
  CHECK(light.first < 0.1);
  CHECK(light.second < 0.02);  // recovered
  CHECK(strong.first > 0.8);   // fell
}

TEST_CASE("the same commands give the same trajectory, a different start a different one") {
  auto run = [](double y) {
    Rng rng(3);
    auto t = std::make_shared<Heightfield>(make_runway(TerrainType::Discrete, 0.5, rng).field);
    KinematicHarness h;
    REQUIRE(h.set_terrain(t).ok());
    ResetSpec rs;
    rs.x = 1.0;
    rs.y = y;
    h.reset(rs);
    const Vector<double> q0 = default_pose(h.config().robot);
    for (int s = 0; s < 400; ++s) {
      Vector<double> q = q0;
      q(0) += 0.3 * std::sin(0.05 * s);
      q(9) += 0.3 * std::sin(0.07 * s);
      h.set_joint_command(hold(h, q));
      h.step();
    }
    return h.base_pose().position;
  };
  const Eigen::Vector3d a = run(1.5), b = run(1.5), c = run(1.45);
  CHECK(a == b);
  CHECK((a - c).norm() > 1e-6);
}

TEST_CASE("the harness passes the adapter checks on flat ground and on a staircase tile") {
  KinematicHarness h;
  const Status s = check_adapter(h, h.config().robot);
  INFO(s.message());
  CHECK(s.ok());
  // stairs without surface roughness, the robot on the start platform
  Rng rng(2);
  TerrainTileConfig tile;
  tile.length = 6;
  tile.width = 3;
  tile.roughness = false;
  KinematicHarness h2;
  REQUIRE(h2.set_terrain(std::make_shared<Heightfield>(generate_terrain(TerrainType::StairsUp, 0.5, tile, rng).field)).ok());
  AdapterCheckOptions o;
  o.x = 1.0;
  o.y = 1.5;
  const Status s2 = check_adapter(h2, h2.config().robot, o);
  INFO(s2.message());
  CHECK(s2.ok());
}

namespace {
// an adapter that reports base velocities in the world frame (the classic MuJoCo mistake)
struct WorldFrameTwist : KinematicHarness {
  using KinematicHarness::KinematicHarness;
  BaseTwist base_twist() const {
    BaseTwist t = KinematicHarness::base_twist();
    t.linear = rotation_wxyz(base_pose().quat_wxyz) * t.linear;
    return t;
  }
};
// an adapter whose heightfield hook hands out another terrain than the one it reads
struct OtherHeightfield : KinematicHarness {
  std::shared_ptr<Heightfield> other = std::make_shared<Heightfield>(make_heightfield(80, 80, 0.05, 0.0, 0.0, 0.05f));
  const Heightfield* terrain() const { return other.get(); }
};
// an adapter whose joints have other names
struct Renamed : KinematicHarness {
  std::vector<std::string> joint_names() const {
    std::vector<std::string> n = KinematicHarness::joint_names();
    n[3] = "knee";
    return n;
  }
};
}  // namespace

TEST_CASE("the adapter checks catch a world-frame velocity and unknown joint names") {
  static_assert(is_simulator_adapter_v<WorldFrameTwist>);
  WorldFrameTwist w;
  const Status s = check_adapter(w, w.config().robot);
  CHECK_FALSE(s.ok());
  CHECK(s.message().find("base_twist") != std::string::npos);
  Renamed r;
  const Status s2 = check_adapter(r, r.config().robot);
  CHECK_FALSE(s2.ok());
  CHECK(s2.message().find("joint_names") != std::string::npos);
  static_assert(has_heightfield_terrain_v<OtherHeightfield>);
  OtherHeightfield o;
  REQUIRE(o.set_terrain(std::make_shared<Heightfield>(make_heightfield(80, 80, 0.05))).ok());
  const Status s3 = check_adapter(o, o.config().robot);
  CHECK_FALSE(s3.ok());
  CHECK(s3.message().find("terrain") != std::string::npos);
}

namespace {
struct NotAnAdapter {
  double physics_dt() const { return 0.005; }
};
// the harness through the adapter contract only (no model for the scripted gait)
struct ContractOnly : private KinematicHarness {
  using KinematicHarness::apply_base_force, KinematicHarness::base_pose, KinematicHarness::base_twist, KinematicHarness::foot,
      KinematicHarness::illegal_contacts, KinematicHarness::imu, KinematicHarness::joint_names, KinematicHarness::joint_positions,
      KinematicHarness::joint_torques, KinematicHarness::joint_velocities, KinematicHarness::n_feet,
      KinematicHarness::penalised_contacts, KinematicHarness::physics_dt, KinematicHarness::reset,
      KinematicHarness::set_joint_command, KinematicHarness::step, KinematicHarness::terrain_height;
};
}  // namespace

TEST_CASE("the contract trait tells adapters from other types") {
  static_assert(is_simulator_adapter_v<KinematicHarness>);
  static_assert(!is_simulator_adapter_v<NotAnAdapter>);
  static_assert(!is_simulator_adapter_v<int>);
  // the scripted gait's model: the harness is one, an adapter without the model is not
  static_assert(is_gait_model_v<KinematicHarness>);
  static_assert(is_simulator_adapter_v<ContractOnly> && !is_gait_model_v<ContractOnly>);
  static_assert(!is_gait_model_v<NotAnAdapter>);
  static_assert(!is_gait_model_v<int>);
  CHECK(true);
}

TEST_CASE("malformed joint commands are ignored and bad configs are refused") {
  KinematicHarness h;
  JointCommand bad = JointCommand::zeros(5);
  h.set_joint_command(bad);
  JointCommand nan = JointCommand::zeros(12);
  nan.q(2) = std::nan("");
  h.set_joint_command(nan);
  h.apply_base_force(Eigen::Vector3d(std::nan(""), 0, 0));
  for (int s = 0; s < 20; ++s) h.step();
  CHECK(h.base_pose().position.allFinite());
  HarnessConfig c;
  c.physics_dt = 0;
  CHECK_FALSE(validate(c).ok());
  c = HarnessConfig{};
  c.trip_depth = 0.001;
  CHECK_FALSE(validate(c).ok());
  c = HarnessConfig{};
  c.robot.joints.pop_back();
  CHECK(validate(c).message().find("12 leg joints") != std::string::npos);
  Heightfield broken = make_heightfield(4, 4, 0.05);
  broken.heights(1, 1) = std::nanf("");
  CHECK_FALSE(h.set_terrain(std::make_shared<Heightfield>(broken)).ok());
}

TEST_CASE("a command with a NaN or Inf anywhere is ignored: the previous command holds") {
  JointCommand good = JointCommand::zeros(12);
  KinematicHarness ref;
  for (Index j = 0; j < 12; ++j) good.q(j) = ref.config().robot.joints[static_cast<std::size_t>(j)].default_position;
  good.q(3) += 0.3;  // a knee bend, so that the command is not what the harness starts with
  good.kp.setConstant(80);
  good.kd.setConstant(2);
  ref.set_joint_command(good);
  for (int s = 0; s < 40; ++s) ref.step();
  for (int field = 0; field < 5; ++field)
    for (double bad : {std::nan(""), std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()}) {
      KinematicHarness h;
      h.set_joint_command(good);
      JointCommand b = good;
      Vector<double>* v[] = {&b.q, &b.qd, &b.kp, &b.kd, &b.tau_ff};
      (*v[field])(7) = bad;
      h.set_joint_command(b);
      for (int s = 0; s < 40; ++s) h.step();
      INFO("field " << field << " = " << bad);
      CHECK((h.base_pose().position - ref.base_pose().position).norm() == 0.0);
    }
}

TEST_CASE("harness parameters by name: set, scaled, unknown names and bad values refused") {
  HarnessConfig c;
  REQUIRE(set_harness_parameter(c, "contact_epsilon", 0.02).ok());
  CHECK(c.contact_epsilon == 0.02);
  REQUIRE(set_harness_parameter(c, "support_margin_y", 0.12).ok());
  CHECK(c.support_margin_y == 0.12);
  const std::array<double, 6> before = c.joint_inertia;
  REQUIRE(set_harness_parameter(c, "joint_inertia_scale", 2.0).ok());
  for (std::size_t i = 0; i < 6; ++i) CHECK(c.joint_inertia[i] == 2.0 * before[i]);
  CHECK(validate(c).ok());
  const Status unknown = set_harness_parameter(c, "contact_epsilom", 0.01);
  CHECK_FALSE(unknown.ok());
  CHECK(unknown.message().find("contact_epsilom") != std::string::npos);
  CHECK(unknown.message().find("contact_epsilon") != std::string::npos);  // the known names listed
  REQUIRE(set_harness_parameter(c, "contact_epsilon", -0.01).ok());        // stored; validate() refuses it
  CHECK_FALSE(validate(c).ok());
  c = HarnessConfig{};
  REQUIRE(set_harness_parameter(c, "joint_inertia_scale", 0.0).ok());
  CHECK(validate(c).message().find("joint_inertia") != std::string::npos);
}

TEST_CASE("standing at the default pose for 10 s: the feet stay on the ground, the pelvis at its height") {
  // the sway of a PD-held stance passes the load between the feet many times; each hand-over
  // once wrote the legs' disagreement into where the feet rest, and the feet climbed into the
  // air (10 cm in 2 s)
  Rng rng(3);
  for (bool rough : {false, true}) {
    INFO((rough ? "rough ground" : "flat ground"));
    KinematicHarness h;
    if (rough) REQUIRE(h.set_terrain(std::make_shared<Heightfield>(make_runway(TerrainType::Flat, 0.3, rng).field)).ok());
    ResetSpec rs;
    rs.x = 1.0;
    rs.y = 1.5;
    h.reset(rs);
    JointCommand c = JointCommand::zeros(12);
    for (Index i = 0; i < 12; ++i) {
      const JointSpec& j = h.config().robot.joints[static_cast<std::size_t>(i)];
      c.q(i) = j.default_position;
      c.kp(i) = j.kp;
      c.kd(i) = j.kd;
    }
    double worst_pin = 0, lowest = 1e9, highest = -1e9;
    const double sole = h.config().leg.sole_depth();
    for (int s = 0; s < 2000; ++s) {
      h.set_joint_command(c);
      h.step();
      for (int k = 0; k < 2; ++k) {
        Eigen::Vector3d p;
        Eigen::Matrix3d R;
        if (h.foot_pin(k, p, R)) worst_pin = std::max(worst_pin, p.z() - sole - h.terrain_height(p.x(), p.y()));
      }
      const Eigen::Vector3d b = h.base_pose().position;
      const double above = b.z() - h.terrain_height(b.x(), b.y());
      lowest = std::min(lowest, above);
      highest = std::max(highest, above);
    }
    CHECK(worst_pin < 0.015);  // within contact_epsilon (and the roughness under the sole)
    CHECK(lowest > 0.74);
    CHECK(highest < 0.83);
    CHECK(h.illegal_contacts() == 0);
  }
}

TEST_CASE("random joint targets: the pelvis moves continuously, a fall ends lying still") {
  // Policies explore with noisy targets; each leg then implies its own pelvis pose and the two
  // disagree by decimetres. Passing the pelvis from one leg's answer to the other's at once made
  // it jump (60-120 m/s between two 5 ms steps); the weight now shifts over shift_time.
  auto worst_speed = [](double shift_time, double compliance) {
    HarnessConfig hc;
    hc.shift_time = shift_time;
    hc.joint_compliance = compliance;
    Rng rng(5);
    double v = 0;
    for (int episode = 0; episode < 20; ++episode) {
      KinematicHarness h(hc);
      ResetSpec rs;
      rs.x = 1.0;
      rs.y = 1.5;
      h.reset(rs);
      const Vector<double> q0 = default_pose(hc.robot);
      Vector<double> q = q0;
      for (int s = 0; s < 1000 && h.tip_angle() < 1.0; ++s) {
        if (s % 4 == 0)
          for (Index i = 0; i < 12; ++i) q(i) = q0(i) + rng.uniform(-0.3, 0.3);
        h.set_joint_command(hold(h, q));
        h.step();
        v = std::max(v, h.base_twist().linear.norm());
      }
    }
    return v;
  };
  // (the blend alone: with the feet taking the disagreement, as the shift was made for)
  const double shifted = worst_speed(0.05, 0.0), at_once = worst_speed(0.0, 0.0);
  CHECK(shifted < 20.0);
  CHECK(at_once > 2.0 * shifted);  // the mechanism: without the shift the pelvis jumps
  // with the joints closing the chain (the default) the pelvis moves as the legs move it: no
  // faster than one leg with every joint at its velocity limit
  {
    KinematicHarness h;
    const LegFrames& L = h.leg_frames(0);
    double reach = 0;
    for (std::size_t i = 0; i < 6; ++i)
      reach += L.joint_axis[i].cross(-L.joint_point[i]).norm() * h.config().robot.joints[i].velocity_limit;
    const double closed = worst_speed(0.05, 1.0);
    MESSAGE("worst pelvis speed under random targets: " << closed << " m/s with the joints closing the chain, "
                                                        << shifted << " m/s with the feet taking it; one leg at its limits: "
                                                        << reach << " m/s");
    CHECK(closed < reach);
  }

  // pushed over: past recover_limit the tilt only grows until the body lies on the ground,
  // then it lies still (the tilt once chattered at its cap)
  KinematicHarness h;
  const Vector<double> q0 = default_pose(h.config().robot);
  double tilt = 0, max_drop = 0, last_speed = 1e9;
  for (int s = 0; s < 600; ++s) {
    if (s == 40) h.apply_base_force(Eigen::Vector3d(h.mass() * 2.0 / h.physics_dt(), 0, 0));
    h.set_joint_command(hold(h, q0));
    h.step();
    const double a = h.tip_angle();
    if (tilt > h.config().recover_limit) max_drop = std::max(max_drop, tilt - a);
    tilt = a;
    last_speed = h.base_twist().linear.norm();
  }
  CHECK(tilt > 1.0);  // fell
  CHECK(max_drop < 1e-9);
  CHECK(last_speed < 1e-6);
}

// 5 s of small noisy targets around the default pose (new ones every 20 ms) from a fixed spawn,
// until the tilt passes max_tilt: the legs disagree in double support by millimetres to
// centimetres. `each` sees the harness after every step.
template <class Each>
void run_noisy_targets(const HarnessConfig& hc, double max_tilt, Each&& each) {
  REQUIRE(validate(hc).ok());
  KinematicHarness h(hc);
  ResetSpec rs;
  rs.x = 1.0;
  rs.y = 1.5;
  h.reset(rs);
  Rng rng(8);
  const Vector<double> q0 = default_pose(hc.robot);
  Vector<double> q = q0;
  for (int s = 0; s < 1000 && h.tip_angle() < max_tilt; ++s) {
    if (s % 4 == 0)
      for (Index i = 0; i < 12; ++i) q(i) = q0(i) + rng.uniform(-0.04, 0.04);
    h.set_joint_command(hold(h, q));
    h.step();
    each(h);
  }
}

TEST_CASE("slip_tolerance: feet on the ground keep within it of their pins, and slide only beyond it") {
  // small noisy targets around the default pose: the legs disagree in double support by
  // millimetres to centimetres; with no tolerance the pins follow the feet (the feet slide),
  // with one the disagreement below it is absorbed and what exceeds it slides
  auto run = [](double tolerance, double& worst_offset) {
    HarnessConfig hc;
    hc.joint_compliance = 0.0;  // the feet take the legs' disagreement (see the next case)
    hc.slip_tolerance = tolerance;
    worst_offset = 0;
    double slip = 0;
    run_noisy_targets(hc, 0.3, [&](const KinematicHarness& h) {
      for (int k = 0; k < 2; ++k) {
        Eigen::Vector3d p;
        Eigen::Matrix3d R;
        if (h.foot_pin(k, p, R)) worst_offset = std::max(worst_offset, (h.foot(k).position - p).head<2>().norm());
      }
      slip = h.events().total_slip;
    });
    return slip;
  };
  double off_free = 0, off_held = 0;
  const double free = run(0.0, off_free), held = run(0.02, off_held);
  MESSAGE("5 s of noisy targets: the feet slid " << free << " m (pins following), " << held
                                                 << " m with a 2 cm tolerance; a foot off its pin by at most "
                                                 << off_free << " and " << off_held << " m");
  CHECK(free > 0.05);
  CHECK(held < 0.25 * free);
  CHECK(off_free < 1e-9);          // the pin is where the foot is
  CHECK(off_held <= 0.02 + 1e-9);  // never further than the tolerance
  CHECK(off_held > 0.002);         // (the disagreement is absorbed, not gone)
  HarnessConfig bad;
  for (const double t : {-0.01, 0.2, std::nan("")}) {
    bad.slip_tolerance = t;
    CHECK_FALSE(validate(bad).ok());
  }
  REQUIRE(set_harness_parameter(bad, "slip_tolerance", 0.03).ok());
  CHECK(bad.slip_tolerance == 0.03);
}

TEST_CASE("joint_compliance: in double support the joints close the chain, the feet stay where they are") {
  // the same noisy targets: with joint_compliance 0 the blend of two disagreeing legs slides the
  // pinned feet; with 1 (the default) each leg's joints move so that its foot stays on its pin,
  // the pelvis moves only as far as the legs reach, and the joint rates stay those of the motion
  struct Run {
    double slip = 0, worst_offset = 0, worst_rate = 0, worst_reach = 0;
    Index touchdowns = 0;
  };
  auto run = [](double compliance) {
    HarnessConfig hc;
    hc.joint_compliance = compliance;
    Run r;
    Vector<double> qd(12);
    run_noisy_targets(hc, 0.05, [&](const KinematicHarness& h) {
      h.joint_velocities(qd);
      r.worst_rate = std::max(r.worst_rate, qd.cwiseAbs().maxCoeff());
      Eigen::Vector3d mid = Eigen::Vector3d::Zero();
      int pinned = 0;
      for (int k = 0; k < 2; ++k) {
        Eigen::Vector3d p;
        Eigen::Matrix3d R;
        if (!h.foot_pin(k, p, R)) continue;
        r.worst_offset = std::max(r.worst_offset, (h.foot(k).position - p).head<2>().norm());
        mid += p;
        ++pinned;
      }
      if (pinned == 2)
        r.worst_reach = std::max(r.worst_reach, (h.base_pose().position - 0.5 * mid).head<2>().norm());
      r.slip = h.events().total_slip;
      r.touchdowns = h.events().touchdowns;
    });
    return r;
  };
  const Run feet = run(0.0), joints = run(1.0), half = run(0.5);
  MESSAGE("5 s of noisy targets: the feet slid " << feet.slip << " m with joint_compliance 0, " << half.slip
                                                 << " m with 0.5, " << joints.slip << " m with 1; a foot off its pin by "
                                                 << joints.worst_offset << " m, joint rates up to " << joints.worst_rate
                                                 << " rad/s, the pelvis " << joints.worst_reach << " m from between the feet");
  CHECK(feet.slip > 0.05);
  CHECK(half.slip < 0.75 * feet.slip);
  CHECK(joints.slip < 0.01 * feet.slip);
  CHECK(joints.worst_offset < 1e-3);  // the leg reaches its pin (a linearised step per physics step)
  CHECK(joints.worst_reach < 0.10);   // the pelvis stays over its feet
  CHECK(joints.worst_rate < 5.0);     // the rates are the motion's, not a correction divided by dt
  CHECK(joints.touchdowns == 0);      // (no step was taken, so the feet never moved)
  HarnessConfig bad;
  for (const double v : {-0.1, 1.5, std::nan("")}) {
    bad.joint_compliance = v;
    CHECK_FALSE(validate(bad).ok());
  }
  REQUIRE(set_harness_parameter(bad, "joint_compliance", 0.25).ok());
  CHECK(bad.joint_compliance == 0.25);
}
