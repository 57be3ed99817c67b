// SPDX-License-Identifier: BSD-3-Clause
// The task layer on the kinematic harness: the observation frame against the adapter's state
// by hand, the history (newest first, filled at reset), the last action, the command's heading
// mode, terminations kept apart from time-outs, bad actions, the height map, and joints
// matched by name whatever the adapter's order.

#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "../support/quiet_task.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <memory>

using namespace cmoe;

namespace {

struct Setup {
  KinematicHarness sim;
  LocomotionTask<KinematicHarness> task;
  Rng rng{7};
  explicit Setup(const TaskConfig& c = test::quiet_task_config()) : task(c, g1_description()) {
    REQUIRE(task.bind(sim).ok());
    EpisodeSpec sp;
    sp.x = 1.0;
    sp.y = 1.0;
    task.reset(sim, sp, rng);
  }
  Vector<float> actor() const {
    Vector<float> o(task.layout().actor_size);
    task.actor_observation(o);
    return o;
  }
  Vector<float> critic() const {
    Vector<float> o(task.layout().critic_size);
    task.critic_observation(o);
    return o;
  }
};

}  // namespace

TEST_CASE("the task's observations have the authors' sizes") {
  Setup s;
  CHECK(s.task.layout().actor_size == 527);
  CHECK(s.task.layout().critic_size == 128);
  CHECK(s.actor().allFinite());
  CHECK(s.critic().allFinite());
}

TEST_CASE("the observation frame is the adapter's state, scaled, in the authors' order") {
  Setup s;
  Vector<double> a = Vector<double>::Zero(12);
  a(3) = 0.5;
  a(7) = -150;  // clipped to -100
  s.task.step(s.sim, a, s.rng);
  const Vector<float> o = s.actor();
  const RobotDescription r = g1_description();
  // the state straight from the adapter
  const BasePose bp = s.sim.base_pose();
  const BaseTwist tw = s.sim.base_twist();
  const Eigen::Vector3d g = projected_gravity_wxyz(bp.quat_wxyz);
  Vector<double> q(12), qd(12);
  s.sim.joint_positions(q);
  s.sim.joint_velocities(qd);
  const double yaw = yaw_wxyz(bp.quat_wxyz);
  const double yaw_rate = std::clamp(0.5 * std::remainder(0.0 + 0.0 - yaw, 2 * 3.14159265358979323846), -1.0, 1.0);
  CHECK(o(0) == doctest::Approx(0.8 * 2.0));
  CHECK(o(1) == doctest::Approx(0.0));
  CHECK(o(2) == doctest::Approx(yaw_rate * 0.25).epsilon(1e-5));
  for (int i = 0; i < 3; ++i) {
    CHECK(o(3 + i) == doctest::Approx(tw.angular(i) * 0.25).epsilon(1e-5));
    CHECK(o(6 + i) == doctest::Approx(g(i)).epsilon(1e-5));
  }
  for (Index j = 0; j < 12; ++j) {
    CHECK(o(9 + j) == doctest::Approx(q(j) - r.joints[static_cast<std::size_t>(j)].default_position).epsilon(1e-5));
    CHECK(o(21 + j) == doctest::Approx(qd(j) * 0.05).epsilon(1e-5));
  }
  CHECK(o(33 + 3) == doctest::Approx(0.5));
  CHECK(o(33 + 7) == doctest::Approx(-100.0));
  // the critic: the same frame, then the base velocity x 2, the disturbance (off), the heights
  const Vector<float> c = s.critic();
  CHECK((c.head(45) - o.head(45)).cwiseAbs().maxCoeff() == 0.0f);
  for (int i = 0; i < 3; ++i) CHECK(c(45 + i) == doctest::Approx(tw.linear(i) * 2.0).epsilon(1e-5));
  CHECK(c.segment(48, 3).isZero());
}

TEST_CASE("the history is newest first, and a reset fills it with the first frame") {
  Setup s;
  const Vector<float> o0 = s.actor();
  for (Index k = 1; k < 10; ++k) CHECK((o0.segment(45 * k, 45) - o0.head(45)).cwiseAbs().maxCoeff() == 0.0f);
  Vector<double> a = Vector<double>::Constant(12, 0.1);
  s.task.step(s.sim, a, s.rng);
  const Vector<float> o1 = s.actor();
  CHECK((o1.segment(45, 45) - o0.head(45)).cwiseAbs().maxCoeff() == 0.0f);  // the old frame moved back
  CHECK(o1(33) == doctest::Approx(0.1));                                     // the new one carries the action
  s.task.step(s.sim, a, s.rng);
  const Vector<float> o2 = s.actor();
  CHECK((o2.segment(90, 45) - o0.head(45)).cwiseAbs().maxCoeff() == 0.0f);
  CHECK((o2.segment(45, 45) - o1.head(45)).cwiseAbs().maxCoeff() == 0.0f);
  // reset: all ten frames the same again
  EpisodeSpec sp;
  s.task.reset(s.sim, sp, s.rng);
  const Vector<float> o3 = s.actor();
  for (Index k = 1; k < 10; ++k) CHECK((o3.segment(45 * k, 45) - o3.head(45)).cwiseAbs().maxCoeff() == 0.0f);
  CHECK(o3.segment(33, 12).isZero());
}

TEST_CASE("the heading command turns into a yaw-rate command, clipped") {
  Setup s;
  s.task.set_command(0.5, 0.0, 0.5);  // the robot faces 0
  s.task.step(s.sim, Vector<double>::Zero(12), s.rng);
  const double yaw = s.task.state().heading;
  CHECK(s.task.state().command.z() == doctest::Approx(std::clamp(0.5 * (0.5 - yaw), -1.0, 1.0)).epsilon(1e-6));
  s.task.set_command(0.5, 0.0, 3.0);
  CHECK(s.task.state().command.z() == doctest::Approx(1.0));
}

TEST_CASE("a time-out truncates, a fall terminates") {
  TaskConfig c = test::quiet_task_config();
  c.episode_seconds = 0.1;
  Setup s(c);
  StepOutcome o;
  Index steps = 0;
  Vector<double> hold = Vector<double>::Zero(12);
  while (!o.terminated && !o.truncated && steps < 100) {
    o = s.task.step(s.sim, hold, s.rng);
    ++steps;
  }
  CHECK(o.truncated);
  CHECK_FALSE(o.terminated);
  CHECK(o.end == EpisodeEnd::TimeOut);
  CHECK(steps == 5);
  // the paper's "1 degree" limit ends an episode as soon as the robot tilts a little
  TaskConfig t = test::quiet_task_config();
  t.termination.tilt_limit = 3.14159265358979323846 / 180.0;
  Setup s2(t);
  Vector<double> lean = Vector<double>::Zero(12);
  lean(4) = lean(10) = 1.0;  // both ankles pitch
  o = StepOutcome{};
  steps = 0;
  while (!o.terminated && !o.truncated && steps < 200) {
    o = s2.task.step(s2.sim, lean, s2.rng);
    ++steps;
  }
  CHECK(o.terminated);
  CHECK_FALSE(o.truncated);
  CHECK(o.end == EpisodeEnd::Tilt);
}

TEST_CASE("non-finite actions count as zero, the observation stays finite") {
  Setup s;
  Vector<double> a = Vector<double>::Zero(12);
  a(0) = std::nan("");
  a(5) = std::numeric_limits<double>::infinity();
  const StepOutcome o = s.task.step(s.sim, a, s.rng);
  CHECK(std::isfinite(o.reward));
  const Vector<float> obs = s.actor();
  CHECK(obs.allFinite());
  CHECK(obs(33) == 0.0f);
  CHECK(obs(38) == 0.0f);
}

TEST_CASE("the height map reads the terrain at the map's points") {
  // a 0.2 m block from x = 1.35 m: the map (x from -0.1 to 0.9 m ahead of the base at x = 1)
  // sees 0 in its first rows and 0.2 from the row at 0.4 m on
  auto hf = std::make_shared<Heightfield>(make_heightfield(80, 60, 0.05));
  for (Index i = 27; i < hf->nx(); ++i) hf->heights.row(i).setConstant(0.2f);
  KinematicHarness sim;
  REQUIRE(sim.set_terrain(hf).ok());
  LocomotionTask<KinematicHarness> task(test::quiet_task_config(), g1_description());
  REQUIRE(task.bind(sim).ok());
  Rng rng(1);
  EpisodeSpec sp;
  sp.x = 1.0;
  sp.y = 1.5;
  task.reset(sim, sp, rng);
  const Vector<float>& h = task.heights();
  const double bx = task.state().base_position.x();
  for (Index ix = 0; ix < 11; ++ix) {
    const double x = bx - 0.1 + 0.1 * static_cast<double>(ix);
    const double expect = sim.terrain_height(x, task.state().base_position.y());
    INFO("row " << ix);
    CHECK(h(ix * 7 + 3) == doctest::Approx(expect).epsilon(1e-5));
  }
  CHECK(h(0) == doctest::Approx(0.0));
  CHECK(h(10 * 7 + 3) == doctest::Approx(0.2));
  Vector<float> o(527);
  task.actor_observation(o);
  CHECK(o(450 + 10 * 7 + 3) == doctest::Approx(0.2 * 5.0));
}

namespace {
// the harness with its joints reported in reverse order
struct Reversed : KinematicHarness {
  std::vector<std::string> joint_names() const {
    std::vector<std::string> n = KinematicHarness::joint_names();
    return std::vector<std::string>(n.rbegin(), n.rend());
  }
  static Vector<double> flip(const Vector<double>& v) { return v.reverse(); }
  void joint_positions(VectorRef<double> o) const {
    Vector<double> v(12);
    KinematicHarness::joint_positions(v);
    o = v.reverse();
  }
  void joint_velocities(VectorRef<double> o) const {
    Vector<double> v(12);
    KinematicHarness::joint_velocities(v);
    o = v.reverse();
  }
  void joint_torques(VectorRef<double> o) const {
    Vector<double> v(12);
    KinematicHarness::joint_torques(v);
    o = v.reverse();
  }
  void set_joint_command(const JointCommand& c) {
    JointCommand r = c;
    r.q = c.q.reverse();
    r.qd = c.qd.reverse();
    r.kp = c.kp.reverse();
    r.kd = c.kd.reverse();
    r.tau_ff = c.tau_ff.reverse();
    KinematicHarness::set_joint_command(r);
  }
  void reset(const ResetSpec& s) {
    ResetSpec r = s;
    if (r.q.size() == 12) r.q = s.q.reverse();
    KinematicHarness::reset(r);
  }
};
}  // namespace

TEST_CASE("joints are matched by name: an adapter in another order gives the same episode") {
  static_assert(is_simulator_adapter_v<Reversed>);
  TaskConfig c = test::quiet_task_config();
  KinematicHarness plain;
  Reversed rev;
  LocomotionTask<KinematicHarness> t1(c, g1_description());
  LocomotionTask<Reversed> t2(c, g1_description());
  REQUIRE(t1.bind(plain).ok());
  REQUIRE(t2.bind(rev).ok());
  Rng r1(4), r2(4);
  EpisodeSpec sp;
  t1.reset(plain, sp, r1);
  t2.reset(rev, sp, r2);
  Vector<double> a(12);
  for (int s = 0; s < 20; ++s) {
    for (Index j = 0; j < 12; ++j) a(j) = 0.3 * std::sin(0.3 * s + static_cast<double>(j));
    t1.step(plain, a, r1);
    t2.step(rev, a, r2);
  }
  Vector<float> o1(527), o2(527);
  t1.actor_observation(o1);
  t2.actor_observation(o2);
  CHECK((o1 - o2).cwiseAbs().maxCoeff() == 0.0f);
  // an adapter missing a joint is refused by name
  struct Missing : KinematicHarness {
    std::vector<std::string> joint_names() const {
      std::vector<std::string> n = KinematicHarness::joint_names();
      n[0] = "waist_yaw_joint";
      return n;
    }
  } missing;
  LocomotionTask<Missing> t3(c, g1_description());
  const Status st = t3.bind(missing);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("left_hip_pitch_joint") != std::string::npos);
}

TEST_CASE("task configs out of range are refused") {
  TaskConfig c;
  CHECK(validate(c).ok());
  c.episode_seconds = 0;
  CHECK_FALSE(validate(c).ok());
  c = TaskConfig{};
  c.termination.tilt_limit = -1;
  CHECK_FALSE(validate(c).ok());
  c = TaskConfig{};
  c.map.rows = 5;
  CHECK_FALSE(validate(c).ok());
  c = TaskConfig{};
  c.randomization.kp_min = 2;
  CHECK_FALSE(validate(c).ok());
}

TEST_CASE("domain randomisation draws the payload and the gains per episode") {
  TaskConfig c = test::quiet_task_config();
  c.randomization.enabled = true;
  c.randomization.disable_disturbances();
  KinematicHarness sim;
  LocomotionTask<KinematicHarness> task(c, g1_description());
  REQUIRE(task.bind(sim).ok());
  Rng rng(3);
  double lo = 1e9, hi = -1e9;
  for (int e = 0; e < 40; ++e) {
    task.reset(sim, EpisodeSpec{}, rng);
    lo = std::min(lo, sim.mass());
    hi = std::max(hi, sim.mass());
  }
  CHECK(lo >= 32.1 - 1.0 - 1e-9);
  CHECK(hi <= 32.1 + 2.0 + 1e-9);
  CHECK(hi - lo > 1.5);  // spread over most of the range
  c.randomization.payload_min = 3;
  c.randomization.payload_max = 1;
  CHECK_FALSE(validate(c).ok());
}

TEST_CASE("the initial pose is drawn around the default angles, and start_nominal() starts from them") {
  TaskConfig c = test::quiet_task_config();
  c.randomization.enabled = true;
  c.randomization.disable_disturbances();
  const RobotDescription robot = g1_description();
  KinematicHarness sim;
  LocomotionTask<KinematicHarness> task(c, robot);
  REQUIRE(task.bind(sim).ok());
  Rng rng(4);
  task.reset(sim, EpisodeSpec{}, rng);
  Vector<double> q(12);
  sim.joint_positions(q);
  double off = 0;  // (the harness's joint order is the robot's)
  for (Index i = 0; i < 12; ++i) off = std::max(off, std::abs(q(i) - robot.joints[static_cast<std::size_t>(i)].default_position));
  CHECK(off > 0.01);
  c.randomization.start_nominal();
  CHECK(c.randomization.initial_q_scale_min == 1.0);
  CHECK(c.randomization.initial_q_scale_max == 1.0);
  CHECK(validate(c).ok());
  LocomotionTask<KinematicHarness> nominal(c, robot);
  REQUIRE(nominal.bind(sim).ok());
  for (int e = 0; e < 3; ++e) {
    nominal.reset(sim, EpisodeSpec{}, rng);
    sim.joint_positions(q);
    for (Index i = 0; i < 12; ++i) CHECK(q(i) == doctest::Approx(robot.joints[static_cast<std::size_t>(i)].default_position).epsilon(1e-12));
  }
}

TEST_CASE("the disturbance force is redrawn every interval, and disable_disturbances() turns it and the pushes off") {
  TaskConfig c = test::quiet_task_config();
  c.randomization.enabled = true;
  REQUIRE(c.randomization.has_disturbances());
  Setup on(c);
  const Vector<double> a = Vector<double>::Zero(12);
  Eigen::Vector3d prev = Eigen::Vector3d::Constant(1e9);
  int draws = 0;
  for (int k = 0; k < 24; ++k) {
    on.task.step(on.sim, a, on.rng);
    const Eigen::Vector3d f = on.task.disturbance();
    CHECK(std::abs(f.x()) <= 30.0);
    CHECK(std::abs(f.y()) <= 30.0);
    CHECK(f.z() == 0.0);
    // the critic sees the force as it acts
    const Vector<float> cr = on.critic();
    for (int i = 0; i < 3; ++i) CHECK(cr(48 + i) == doctest::Approx(f(i)).epsilon(1e-5));
    if (f != prev) ++draws;
    prev = f;
  }
  CHECK(draws == 3);  // 24 policy steps, a new force every 8
  CHECK(prev.head<2>().norm() > 0.0);

  RandomizationConfig none = c.randomization;
  none.enabled = false;
  CHECK_FALSE(none.has_disturbances());  // (the randomisation off takes them with it)
  c.randomization.disable_disturbances();
  CHECK_FALSE(c.randomization.has_disturbances());
  CHECK(c.randomization.enabled);  // the rest of the randomisation stays on
  Setup off(c);
  for (int k = 0; k < 24; ++k) {
    off.task.step(off.sim, a, off.rng);
    CHECK(off.task.disturbance().isZero());
    CHECK(off.critic().segment(48, 3).isZero());
  }
}

namespace {
// the harness without its heightfield hook: the task reads the terrain point by point
struct PointQueriesOnly : KinematicHarness {
  const Heightfield* terrain() const = delete;
};
}  // namespace

TEST_CASE("the task's height maps are the same through the heightfield hook and point by point") {
  static_assert(has_heightfield_terrain_v<KinematicHarness>);
  static_assert(!has_heightfield_terrain_v<PointQueriesOnly>);
  Rng trng(5);
  auto hf = std::make_shared<Heightfield>(make_runway(TerrainType::StairsUp, 0.5, trng).field);
  KinematicHarness fast;
  PointQueriesOnly slow;
  REQUIRE(fast.set_terrain(hf).ok());
  REQUIRE(slow.set_terrain(hf).ok());
  TaskConfig c;  // the height noise on: offsets, yaw noise, salt and pepper, additive, delay
  REQUIRE(c.height_noise_enabled);
  LocomotionTask<KinematicHarness> ta(c, g1_description());
  LocomotionTask<PointQueriesOnly> tb(c, g1_description());
  REQUIRE(ta.bind(fast).ok());
  REQUIRE(tb.bind(slow).ok());
  Rng ra(3), rb(3);
  EpisodeSpec sp;
  sp.x = 1.8;  // the map over the first risers
  sp.y = 1.5;
  sp.yaw = 0.3;
  sp.terrain = TerrainType::StairsUp;
  sp.difficulty = 0.5;
  ta.reset(fast, sp, ra);
  tb.reset(slow, sp, rb);
  const Vector<double> a = Vector<double>::Zero(12);
  for (int s = 0; s < 25; ++s) {
    CHECK((ta.heights() - tb.heights()).cwiseAbs().maxCoeff() <= 1e-6f);
    CHECK((ta.clean_heights() - tb.clean_heights()).cwiseAbs().maxCoeff() <= 1e-6f);
    (void)ta.step(fast, a, ra);
    (void)tb.step(slow, a, rb);
  }
  CHECK(ta.clean_heights().maxCoeff() > 0.1f);  // it saw the stairs
}
