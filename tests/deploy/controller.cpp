// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/deploy/controller.hpp"
#include "cmoe/deploy/policy_spec.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "../support/quiet_task.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

using namespace cmoe;

namespace {

std::shared_ptr<const ActorCritic<float>> small_model(std::uint64_t seed = 1) {
  // the paper's observation (527 in, 12 out) with narrow layers: the numbers are not the point
  ActorCriticConfig c = official_config(PolicyVariant::CMoE);
  c.actor_hidden = {32, 16};
  c.critic_hidden = {32, 16};
  c.gate_hidden = {16};
  Rng rng(seed);
  return std::make_shared<const ActorCritic<float>>(make_actor_critic<float>(c, rng));
}

// a measurement of a robot standing still at the default pose with a flat, fresh map
struct Still {
  std::vector<double> q, qd;
  std::vector<float> heights;
  Measurement m;
  explicit Still(const PolicySpec& s) : q(static_cast<std::size_t>(s.n_joints())), qd(q.size(), 0.0), heights(77, 0.0f) {
    for (std::size_t i = 0; i < q.size(); ++i) q[i] = s.robot.joints[i].default_position;
    m.joint_positions = q.data();
    m.joint_velocities = qd.data();
    m.heights = heights.data();
    m.command = Eigen::Vector3d(0.5, 0, 0);
    m.time = 10.0;
    m.heights_time = 9.95;
  }
};

PolicyController controller(ControllerConfig c = {}, std::uint64_t seed = 1) {
  auto r = make_controller(paper_policy_spec(), small_model(seed), std::move(c));
  REQUIRE(r.ok());
  return std::move(r).value();
}

}  // namespace

TEST_CASE("the controller builds the task's observation and its targets from the same measurements") {
  // the training task on the harness and a controller fed what a robot would measure: the same
  // 527 values and the same PD targets, step after step
  auto model = small_model(3);
  KinematicHarness sim;
  LocomotionTask<KinematicHarness> task(test::quiet_task_config(), g1_description());
  REQUIRE(task.bind(sim).ok());
  Rng rng(2);
  EpisodeSpec sp;
  sp.x = 1.0;
  sp.y = 1.0;
  task.reset(sim, sp, rng);
  auto made = make_controller(paper_policy_spec(), model);
  REQUIRE(made.ok());
  PolicyController ctl = std::move(made).value();
  Vector<float> task_obs(task.layout().actor_size);
  Vector<double> q(12), qd(12);
  const RobotDescription g1 = g1_description();
  int compared = 0;
  for (int s = 0; s < 30; ++s) {
    task.actor_observation(task_obs);
    Measurement m;
    m.angular_velocity = sim.base_twist().angular;
    m.quat_wxyz = sim.base_pose().quat_wxyz;
    sim.joint_positions(q);  // the harness's order is the policy's
    sim.joint_velocities(qd);
    m.joint_positions = q.data();
    m.joint_velocities = qd.data();
    m.command = task.state().command;
    m.heights = task.heights().data();
    m.time = m.heights_time = 0.02 * s;
    const ControllerOutput& out = ctl.step(m);
    REQUIRE(out.mode == ControllerMode::Running);
    INFO("step " << s);
    CHECK((ctl.observation() - task_obs).cwiseAbs().maxCoeff() <= 1e-6f);
    // the task runs the controller's action; its targets are the controller's (within limits)
    const Vector<double> a = ctl.action().cast<double>();
    const StepOutcome o = task.step(sim, a, rng);
    for (Index i = 0; i < 12; ++i) {
      const JointSpec& j = g1.joints[static_cast<std::size_t>(i)];
      const double expect = std::clamp(j.default_position + 0.25 * task.state().action(i), j.lower, j.upper);
      CHECK(out.q(i) == doctest::Approx(expect).epsilon(1e-12));
      CHECK(out.kp(i) == j.kp);
      CHECK(out.kd(i) == j.kd);
    }
    ++compared;
    if (o.terminated || o.truncated) break;
  }
  CHECK(compared >= 5);
  CHECK(ctl.stats().good_ticks == static_cast<std::uint64_t>(compared));
}

TEST_CASE("the first tick fills the history, reset() starts it afresh") {
  PolicyController c = controller();
  Still st(c.spec());
  (void)c.step(st.m);
  const Vector<float> first = c.observation();
  for (Index k = 1; k < 10; ++k) CHECK(first.segment(45 * k, 45) == first.head(45));
  CHECK(first.segment(9, 12).cwiseAbs().maxCoeff() == 0.0f);  // at q0
  CHECK(first(0) == doctest::Approx(1.0));                    // 0.5 m/s x 2
  const Vector<double> fed = c.last_action();
  CHECK(fed.cwiseAbs().maxCoeff() > 0.0);
  st.qd[3] = 2.0;
  (void)c.step(st.m);
  CHECK(c.observation()(21 + 3) == doctest::Approx(0.1));       // the knee's q̇ x 0.05, newest
  CHECK(c.observation()(45 + 21 + 3) == doctest::Approx(0.0));  // the frame before
  CHECK((c.observation().segment(33, 12) - fed.cast<float>()).cwiseAbs().maxCoeff() == 0.0f);  // fed back
  c.reset();
  (void)c.step(st.m);
  for (Index k = 1; k < 10; ++k) CHECK(c.observation().segment(45 * k, 45) == c.observation().head(45));
  CHECK(c.observation().segment(33, 12).cwiseAbs().maxCoeff() == 0.0f);  // no last action after a reset
}

TEST_CASE("joints are matched by name: a robot with another motor order gets its own order back") {
  const PolicySpec spec = paper_policy_spec();
  std::vector<std::string> reversed = spec.robot.joint_names();
  std::reverse(reversed.begin(), reversed.end());
  ControllerConfig rc;
  rc.robot_joint_names = reversed;
  PolicyController a = controller(), b = controller(rc);
  Still sa(spec), sb(spec);
  sa.q[0] += 0.1;  // left hip pitch
  sa.qd[4] = -1.0;
  std::reverse_copy(sa.q.begin(), sa.q.end(), sb.q.begin());
  std::reverse_copy(sa.qd.begin(), sa.qd.end(), sb.qd.begin());
  for (int s = 0; s < 3; ++s) {
    const ControllerOutput oa = a.step(sa.m);
    const ControllerOutput& ob = b.step(sb.m);
    CHECK(a.observation() == b.observation());
    for (Index i = 0; i < 12; ++i) {
      CHECK(ob.q(11 - i) == oa.q(i));
      CHECK(ob.kp(11 - i) == oa.kp(i));
    }
  }
  ControllerConfig bad;
  bad.robot_joint_names = reversed;
  bad.robot_joint_names[2] = "left_knee_joint";  // repeated (and the right knee missing)
  auto r = make_controller(spec, small_model(), bad);
  CHECK_FALSE(r.ok());
  INFO(r.error().message());
  CHECK(r.error().message().find("repeated left_knee_joint") != std::string::npos);
  bad.robot_joint_names[2] = "knee";  // unknown
  auto u = make_controller(spec, small_model(), bad);
  CHECK_FALSE(u.ok());
  INFO(u.error().message());
  CHECK(u.error().message().find("knee") != std::string::npos);
}

TEST_CASE("a y-outer elevation grid reads as the policy's x-outer one") {
  ControllerConfig yc;
  yc.grid_order = GridOrder::YOuter;
  PolicyController a = controller(), b = controller(yc);
  const PolicySpec spec = paper_policy_spec();
  Still sa(spec), sb(spec);
  for (Index ix = 0; ix < 11; ++ix)
    for (Index iy = 0; iy < 7; ++iy) {
      const float h = 0.01f * static_cast<float>(ix) - 0.03f * static_cast<float>(iy);
      sa.heights[static_cast<std::size_t>(ix * 7 + iy)] = h;
      sb.heights[static_cast<std::size_t>(iy * 11 + ix)] = h;
    }
  (void)a.step(sa.m);
  (void)b.step(sb.m);
  CHECK(a.observation() == b.observation());
  CHECK(a.observation()(450 + 10 * 7 + 0) == doctest::Approx(0.1 * 5));  // x outer, x 5
}

TEST_CASE("observations are clipped to the spec's +-100") {
  PolicyController c = controller();
  Still st(c.spec());
  st.m.command = Eigen::Vector3d(500.0, 0, 0);  // x 2 = 1000
  (void)c.step(st.m);
  CHECK(c.observation()(0) == 100.0f);
  CHECK(c.output().mode == ControllerMode::Running);
}

TEST_CASE("every kind of bad input is a counted fault answered with the safe command") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  struct Case {
    const char* what;
    std::uint32_t bit;
    void (*spoil)(Still&);
  };
  const Case cases[] = {
      {"NaN angular velocity", kFaultImu, [](Still& s) { s.m.angular_velocity.y() = std::nan(""); }},
      {"Inf orientation", kFaultImu, [](Still& s) { s.m.quat_wxyz(2) = std::numeric_limits<double>::infinity(); }},
      {"a zero quaternion", kFaultImu, [](Still& s) { s.m.quat_wxyz.setZero(); }},
      {"NaN joint position", kFaultJoints, [](Still& s) { s.q[5] = std::nan(""); }},
      {"Inf joint velocity", kFaultJoints, [](Still& s) { s.qd[0] = -std::numeric_limits<double>::infinity(); }},
      {"no joint array", kFaultJoints, [](Still& s) { s.m.joint_velocities = nullptr; }},
      {"NaN command", kFaultCommand, [](Still& s) { s.m.command.z() = std::nan(""); }},
      {"NaN height", kFaultHeights, [](Still& s) { s.heights[40] = std::nanf(""); }},
      {"no height array", kFaultHeights, [](Still& s) { s.m.heights = nullptr; }},
      {"a map 0.5 s old", kFaultStaleMap, [](Still& s) { s.m.heights_time = s.m.time - 0.5; }},
      {"a map from the future", kFaultStaleMap, [](Still& s) { s.m.heights_time = s.m.time + 0.1; }},
      {"NaN time", kFaultStaleMap, [](Still& s) { s.m.time = std::nan(""); }},
  };
  (void)nan;
  (void)inf;
  for (const Case& k : cases) {
    INFO(k.what);
    ControllerConfig cfg;
    cfg.hold_ticks = 3;
    PolicyController c = controller(cfg);
    Still good(c.spec());
    for (int s = 0; s < 2; ++s) (void)c.step(good.m);
    const Vector<double> safe = c.output().q;
    Still bad(c.spec());
    k.spoil(bad);
    const ControllerOutput& o = c.step(bad.m);
    CHECK((o.faults & k.bit) != 0);
    CHECK(o.mode == ControllerMode::Holding);
    CHECK(o.q == safe);  // the last safe targets, with the policy's gains
    CHECK(o.kp(3) == c.spec().robot.joints[3].kp);
    CHECK(c.stats().by_kind[static_cast<std::size_t>(std::log2(k.bit))] == 1);
    CHECK(c.stats().faulted_ticks == 1);
    CHECK(o.q.allFinite());
    // latched: good inputs do not resume the policy; after the hold it damps
    (void)c.step(good.m);
    (void)c.step(good.m);
    CHECK(c.output().mode == ControllerMode::Holding);
    (void)c.step(good.m);
    CHECK(c.output().mode == ControllerMode::Damping);
    CHECK(c.output().kp.cwiseAbs().maxCoeff() == 0.0);
    CHECK(c.output().kd(0) == cfg.damping_kd);
    CHECK(c.output().q(3) == good.q[3]);  // damping about where the joints are
    CHECK(c.stats().good_ticks == 2);
    c.reset();
    CHECK(c.step(good.m).mode == ControllerMode::Running);
    CHECK(c.stats().good_ticks == 3);
  }
}

TEST_CASE("a fault before any good tick damps at once, a non-finite action is a fault") {
  PolicyController c = controller();
  Still bad(c.spec());
  bad.q[0] = std::nan("");
  const ControllerOutput& o = c.step(bad.m);
  CHECK(o.mode == ControllerMode::Damping);
  CHECK(o.q.allFinite());                                    // NaN joint: its default position instead
  CHECK(o.q(0) == c.spec().robot.joints[0].default_position);
  CHECK(o.q(1) == bad.q[1]);
  // a model with a NaN weight (a file would be refused at load; one built in memory is not)
  ActorCritic<float> broken = *small_model();
  broken.actors.experts[0].layers.back().W(0, 0) = std::numeric_limits<float>::quiet_NaN();
  auto made = make_controller(paper_policy_spec(), std::make_shared<const ActorCritic<float>>(broken));
  REQUIRE(made.ok());
  PolicyController d = std::move(made).value();
  Still good(d.spec());
  const ControllerOutput& od = d.step(good.m);
  CHECK((od.faults & kFaultOutput) != 0);
  CHECK(od.mode == ControllerMode::Damping);
  CHECK(od.q.allFinite());
}

TEST_CASE("controllers that cannot work are refused with the reason") {
  PolicySpec spec = paper_policy_spec();
  spec.observation.height_scale = 4.0;  // not what the model was trained with
  auto r = make_controller(spec, small_model());
  CHECK_FALSE(r.ok());
  CHECK(r.error().message().find("observation") != std::string::npos);
  auto n = make_controller(paper_policy_spec(), nullptr);
  CHECK_FALSE(n.ok());
  ControllerConfig cfg;
  cfg.max_map_age = -1;
  auto a = make_controller(paper_policy_spec(), small_model(), cfg);
  CHECK_FALSE(a.ok());
  CHECK(a.error().message().find("max_map_age") != std::string::npos);
  PolicySpec grid = paper_policy_spec();
  grid.map.rows = 12;
  CHECK(validate(grid).message().find("map") != std::string::npos);
  PolicySpec clip = paper_policy_spec();
  clip.observation_clip = 0;
  CHECK_FALSE(validate(clip).ok());
  CHECK(validate(paper_policy_spec()).ok());
}
