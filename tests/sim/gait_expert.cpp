// SPDX-License-Identifier: BSD-3-Clause
// The scripted gait as an imitation teacher: its label is the held target whose PD torque
// averages the gait's torques over the step (checked against the gait's own commands, run
// independently), its labels walk the task that a standing robot does not, it starts its gait
// again where the robot left the plan, with lift_wait its stepping phase waits for the robot's
// foot, label_smoothing moves a label towards the previous action, targets labels give the
// gait's targets at the nominal gains with its feed-forward, and an environment's expert
// follows the episode without changing it, and under label noise the harness's closed chain
// (compliance_rates 0) does not pitch the robot over in double support.

#include "cmoe/rl/runner.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/vec_env.hpp"
#include "../support/flat_episode.hpp"
#include "../support/quiet_task.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

using namespace cmoe;

namespace {

using Episode = test::FlatEpisode;

// `steps` policy steps driven by `act(sim, action)`, the expert observing: the forward distance
double drive(Episode& e, GaitExpert<KinematicHarness>& x, int steps, bool labels) {
  const double x0 = e.sim.base_pose().position.x();
  Vector<double> a = Vector<double>::Zero(12);
  for (int t = 0; t < steps; ++t) {
    if (labels) x.label(e.sim, g1_description(), a);
    const StepOutcome o =
        e.task.step_with_commands(e.sim, a, [&x](const KinematicHarness& h, JointCommand&) { x.observe(h); }, e.rng);
    if (o.terminated || o.truncated) break;
  }
  return e.sim.base_pose().position.x() - x0;
}

}  // namespace

TEST_CASE("the expert's label: the held PD target that averages the gait's torques over the step") {
  Episode e;
  const RobotDescription robot = g1_description();
  GaitExpert<KinematicHarness> x;
  x.reset(e.sim);
  (void)drive(e, x, 40, true);  // somewhere in the walk
  Vector<double> a(12);
  x.label(e.sim, robot, a);
  CHECK(a.allFinite());
  CHECK(a.cwiseAbs().maxCoeff() > 0.05);
  // the gait's own next step, run independently on copies
  KinematicHarness h = e.sim;
  ScriptedGait g = x.gait();
  JointCommand c = JointCommand::zeros(12);
  Eigen::Matrix<double, 12, 1> q, qd, tau_gait = Eigen::Matrix<double, 12, 1>::Zero(), tau_pd = tau_gait;
  for (Index k = 0; k < robot.decimation; ++k) {
    g.command(h, c);
    h.joint_positions(q);
    h.joint_velocities(qd);
    for (Index i = 0; i < 12; ++i) {
      const JointSpec& j = robot.joints[static_cast<std::size_t>(i)];
      CHECK(c.kp(i) == 0.0);  // the gait commands torques
      tau_gait(i) += c.tau_ff(i);
      const double target = j.default_position + robot.action_scale * a(i);
      tau_pd(i) += j.kp * (target - q(i)) - j.kd * qd(i);
    }
    h.set_joint_command(c);
    h.step();
  }
  for (Index i = 0; i < 12; ++i) {
    INFO("joint " << i);
    CHECK(tau_pd(i) == doctest::Approx(tau_gait(i)).epsilon(1e-9).scale(1.0));
  }
  // a label leaves the simulator and the expert's own gait where they were
  const Eigen::Vector3d p = e.sim.base_pose().position;
  Vector<double> again(12);
  x.label(e.sim, robot, again);
  CHECK(again == a);
  CHECK(e.sim.base_pose().position == p);
}

TEST_CASE("targets labels: the held PD target gives the gait's targets at the nominal gains, with its feed-forward") {
  const RobotDescription robot = g1_description();
  for (const double w : {0.0, 20.0}) {
    INFO("label bandwidth " << w);
    Episode e;
    GaitExpertConfig xc;
    xc.label = ExpertLabel::Targets;
    xc.label_bandwidth = w;
    REQUIRE(validate(xc).ok());
    GaitExpert<KinematicHarness> x(xc);
    x.reset(e.sim);
    (void)drive(e, x, 40, true);
    Vector<double> a(12);
    x.label(e.sim, robot, a);
    REQUIRE(a.allFinite());
    // the gait's next step on copies: its targets, their rates and accelerations, its model
    KinematicHarness h = e.sim;
    WalkingGait g = x.teacher();
    JointCommand c = JointCommand::zeros(12);
    Eigen::Matrix<double, 12, 1> q, qd, tau_want = Eigen::Matrix<double, 12, 1>::Zero(), tau_pd = tau_want;
    for (Index k = 0; k < robot.decimation; ++k) {
      g.command(h, c);
      h.joint_positions(q);
      h.joint_velocities(qd);
      const detail::TrackingModel& m = g.tracking_model();
      for (int leg = 0; leg < 2; ++leg) {
        Eigen::Matrix<double, 6, 1> acc;
        for (int r = 0; r < 6; ++r) {
          const Index j = 6 * leg + r;
          acc(r) = m.qdd[static_cast<std::size_t>(j)] + 2 * w * (c.qd(j) - qd(j)) + w * w * (c.q(j) - q(j));
        }
        const Eigen::Matrix<double, 6, 1> inertial = m.H[static_cast<std::size_t>(leg)] * acc;
        for (int r = 0; r < 6; ++r) {
          const Index j = 6 * leg + r;
          const JointSpec& js = robot.joints[static_cast<std::size_t>(j)];
          tau_want(j) += js.kp * (c.q(j) - q(j)) + js.kd * (c.qd(j) - qd(j)) + m.load[static_cast<std::size_t>(j)] + inertial(r);
          tau_pd(j) += js.kp * (js.default_position + robot.action_scale * a(j) - q(j)) - js.kd * qd(j);
        }
      }
      h.set_joint_command(c);
      h.step();
    }
    for (Index i = 0; i < 12; ++i) {
      INFO("joint " << i);
      if (std::abs(a(i)) < 0.999 * robot.action_clip) CHECK(tau_pd(i) == doctest::Approx(tau_want(i)).epsilon(1e-9).scale(1.0));
    }
    // and they are not the torque labels at the same state
    GaitExpertConfig tc = xc;
    tc.label = ExpertLabel::Torque;
    GaitExpert<KinematicHarness> y(tc);
    y.reset(e.sim);
    GaitExpert<KinematicHarness> z(xc);
    z.reset(e.sim);
    Vector<double> ay(12), az(12);
    y.label(e.sim, robot, ay);
    z.label(e.sim, robot, az);
    CHECK((ay - az).cwiseAbs().maxCoeff() > 1e-3);
  }
}

TEST_CASE("targets labels at bandwidth 20 walk the task") {
  Episode e;
  GaitExpertConfig xc;
  xc.label = ExpertLabel::Targets;
  xc.label_bandwidth = 20;
  GaitExpert<KinematicHarness> x(xc);
  x.reset(e.sim);
  const double d = drive(e, x, 250, true);
  MESSAGE("5 s on targets labels: " << d << " m");
  CHECK(d > 1.5);
}

TEST_CASE("the expert's labels walk the task, the zero action stands") {
  Episode walked, stood, stood_restart;
  GaitExpertConfig keep;
  keep.replan = ExpertReplan::Continue;
  GaitExpert<KinematicHarness> x1(keep), x2(keep), x3;
  CHECK(x3.config().replan == ExpertReplan::Restart);
  x1.reset(walked.sim);
  x2.reset(stood.sim);
  x3.reset(stood_restart.sim);
  const double d_walk = drive(walked, x1, 250, true);   // 5 s
  const double d_stand = drive(stood, x2, 250, false);
  const double d_stand_restart = drive(stood_restart, x3, 250, false);
  MESSAGE("5 s: labels " << d_walk << " m, zero action " << d_stand << " m; the standing robot's expert took the plan up "
                         << x2.replans() << " times (restarting " << x3.replans() << " times)");
  CHECK(d_walk > 1.5);
  CHECK(std::abs(d_stand) < 0.3);
  CHECK(d_stand_restart == d_stand);  // the expert only follows
  // the plan walks on while the robot stands: the expert takes it up from the state again,
  // keeping its phase (the heading holds), or starting from the beginning
  CHECK(x2.replans() >= 3);
  CHECK(x2.restarts() == 0);
  CHECK(x3.replans() >= 3);
  CHECK(x3.restarts() == x3.replans());
  CHECK(x1.replans() < x2.replans());
}

TEST_CASE("compliance_rates 0: under label noise the joint rates keep within their limits, and no more pitch over") {
  // The expert's labels with noise of std 0.3 added at every policy step, from the nominal
  // pose: the legs disagree in double support. When the joint rates took up the chain's
  // correction (compliance_rates 1, the model before), a correction of centimetres became a rate
  // of tens of rad/s that the next step carried on; a leg with its knee at the limit then
  // pitched the pelvis over within a few physics steps (a tilt end with the feet down). The
  // correction in the positions only (0, the default) keeps the rates within the joints'
  // limits. Since the reactive gait holds its pelvis over the support while it waits for a lift,
  // it pitches over with either setting far less than it did (0-6 of 40 episodes), so the
  // counts are compared only as no more with 0 than with 1.
  struct Falls {
    int total = 0, tilt = 0;  // falls; of them tilt ends in double support
    double worst_rate = 0;   // the largest joint rate in double support (rad/s)
    double worst_ratio = 0;  // the largest joint rate there over that joint's velocity limit
  };
  const RobotDescription robot = g1_description();
  auto run = [&robot](double rates) {
    HarnessConfig hc;
    hc.compliance_rates = rates;
    KinematicHarness sim(hc);
    LocomotionTask<KinematicHarness> task(test::quiet_task_config(), robot);
    REQUIRE(task.bind(sim).ok());
    GaitExpertConfig xc;
    xc.gait_kind = GaitKind::Reactive;
    GaitExpert<KinematicHarness> expert(xc);
    Rng rng(6);
    Falls f;
    Vector<double> a(12), qd(12);
    for (int e = 0; e < 40; ++e) {
      EpisodeSpec sp;
      sp.x = 1.0;
      sp.y = 1.5;
      task.reset(sim, sp, rng);
      expert.reset(sim);
      for (int t = 0; t < 250; ++t) {
        expert.label(sim, robot, a, &task.state().action);
        for (Index i = 0; i < 12; ++i) a(i) += 0.3 * rng.normal();
        const StepOutcome o = task.step_with_commands(
            sim, a,
            [&](const KinematicHarness& h, JointCommand&) {
              expert.observe(h);
              if (!h.double_support()) return;
              h.joint_velocities(qd);
              f.worst_rate = std::max(f.worst_rate, qd.cwiseAbs().maxCoeff());
              for (Index i = 0; i < 12; ++i)
                f.worst_ratio = std::max(f.worst_ratio, std::abs(qd(i)) / robot.joints[std::size_t(i)].velocity_limit);
            },
            rng);
        if (o.terminated) {
          ++f.total;
          if (o.end == EpisodeEnd::Tilt && sim.double_support()) ++f.tilt;
        }
        if (o.terminated || o.truncated) break;
      }
    }
    return f;
  };
  const Falls before = run(1.0), now = run(0.0);
  MESSAGE("40 noisy-expert episodes: " << before.total << " falls (" << before.tilt
                                       << " tilts in double support) with compliance_rates 1, " << now.total << " ("
                                       << now.tilt << ") with 0; joint rates in double support up to "
                                       << before.worst_rate << " and " << now.worst_rate << " rad/s");
  // the pitch-overs with both feet down (over rng seeds 6-10: 1-6 with 1, 0-3 with 0)
  CHECK(now.tilt <= before.tilt);
  CHECK(now.worst_rate < before.worst_rate);
  // (the legs still move fast under noise; the rates stay within the velocity limits)
  CHECK(now.worst_ratio <= 1.0 + 1e-9);
}

TEST_CASE("lift_wait: the expert's stepping phase waits for the robot's foot") {
  // a robot that stands (the zero action) under an expert that keeps its phase (continue):
  // by default the swing's clock runs on and a foot that never left the ground "lands" past
  // half its swing, so the labels move on to the other foot; with lift_wait they keep asking
  // for the same foot
  GaitExpertConfig runs_on, waits;
  runs_on.replan = waits.replan = ExpertReplan::Continue;
  waits.gait.lift_wait = 0.2;
  REQUIRE(validate(waits).ok());
  Episode e1, e2, e3;
  GaitExpert<KinematicHarness> x1(runs_on), x2(waits), x3(waits);
  x1.reset(e1.sim);
  x2.reset(e2.sim);
  x3.reset(e3.sim);
  const double d1 = drive(e1, x1, 250, false);  // 5 s
  const double d2 = drive(e2, x2, 250, false);
  MESSAGE("a standing robot, 5 s: the expert's landings " << x1.gait().steps() << " (unlifted "
                                                           << x1.gait().unlifted_landings() << "), with lift_wait "
                                                           << x2.gait().steps() << "; plans taken up " << x1.replans()
                                                           << " and " << x2.replans() << " times");
  CHECK(d1 == d2);  // the expert only follows
  CHECK(x1.gait().unlifted_landings() >= 4);
  CHECK(x1.gait().unlifted_landings() == x1.gait().steps());
  CHECK(x2.gait().steps() == 0);
  CHECK(x2.gait().unlifted_landings() == 0);
  CHECK(x2.replans() < x1.replans());  // the plan holds while it waits
  // the labels still walk: the first foot lifts, and the clock runs on from there
  const double d3 = drive(e3, x3, 250, true);
  MESSAGE("the labels with lift_wait, 5 s: " << d3 << " m, " << x3.gait().steps() << " steps");
  CHECK(d3 > 1.5);
  CHECK(x3.gait().steps() >= 8);
  CHECK(x3.gait().unlifted_landings() == 0);
}

TEST_CASE("label_smoothing: the label moves towards the previous action, s of the way") {
  GaitExpertConfig plain, smooth;
  smooth.label_smoothing = 0.3;
  REQUIRE(validate(smooth).ok());
  Episode e;
  GaitExpert<KinematicHarness> x(plain), y(smooth);
  x.reset(e.sim);
  y.reset(e.sim);
  const RobotDescription robot = g1_description();
  Vector<double> a = Vector<double>::Zero(12);
  for (int t = 0; t < 30; ++t) {  // into the walk, both experts following it
    x.label(e.sim, robot, a);
    (void)e.task.step_with_commands(e.sim, a, [&](const KinematicHarness& h, JointCommand&) {
      x.observe(h);
      y.observe(h);
    }, e.rng);
  }
  Vector<double> raw(12), smoothed(12), alone(12);
  x.label(e.sim, robot, raw);
  Vector<double> previous = e.task.state().action;  // the action executed last
  REQUIRE(previous.allFinite());
  y.label(e.sim, robot, smoothed, &previous);
  y.label(e.sim, robot, alone);  // no previous action: the gait's own label
  CHECK(alone == raw);
  for (Index i = 0; i < 12; ++i) {
    INFO("joint " << i);
    CHECK(smoothed(i) == doctest::Approx(0.3 * previous(i) + 0.7 * raw(i)).epsilon(1e-12).scale(1.0));
  }
  CHECK((smoothed - raw).cwiseAbs().maxCoeff() > 1e-3);  // (the walk's labels differ from the last action)
  // a previous action out of the clip counts as clipped; a non-finite entry leaves the label
  previous(0) = 1e9;
  previous(1) = std::numeric_limits<double>::quiet_NaN();
  y.label(e.sim, robot, smoothed, &previous);
  CHECK(smoothed(0) == doctest::Approx(0.3 * robot.action_clip + 0.7 * raw(0)).epsilon(1e-12));
  CHECK(smoothed(1) == raw(1));
  // without smoothing a previous action changes nothing
  x.label(e.sim, robot, alone, &previous);
  CHECK(alone == raw);
  // out of range
  for (const double bad : {-0.1, 0.96, std::numeric_limits<double>::quiet_NaN()}) {
    GaitExpertConfig c;
    c.label_smoothing = bad;
    const Status st = validate(c);
    CHECK_FALSE(st.ok());
    CHECK(st.message().find("label_smoothing") != std::string::npos);
  }
  GaitExpertConfig most;
  most.label_smoothing = 0.95;
  CHECK(validate(most).ok());
}

namespace {
// the gait walking the harness for `n` physics steps (stall: the robot held where it is, by PD
// on its joint positions, while the gait's clock runs on); false if it fell
bool gait_steps(KinematicHarness& h, ScriptedGait& g, Index n, bool stall = false) {
  JointCommand cmd = JointCommand::zeros(12), hold = JointCommand::zeros(12);
  Eigen::Matrix<double, 12, 1> q;
  for (Index i = 0; i < n; ++i) {
    g.command(h, cmd);
    if (stall) {
      h.joint_positions(q);
      for (Index j = 0; j < 12; ++j) {
        const JointSpec& js = h.robot().joints[static_cast<std::size_t>(j)];
        hold.q(j) = q(j);
        hold.kp(j) = js.kp;
        hold.kd(j) = js.kd;
      }
    }
    h.set_joint_command(stall ? hold : cmd);
    h.step();
    if (h.illegal_contacts() > 0 || projected_gravity_wxyz(h.base_pose().quat_wxyz).head<2>().norm() > 0.3) return false;
  }
  return true;
}
}  // namespace

TEST_CASE("replan() takes the plan up where the pelvis is, keeping the steps and the swing's foothold") {
  for (const bool in_swing : {true, false}) {
    INFO((in_swing ? "in single support" : "in double support"));
    KinematicHarness h;
    ResetSpec rs;
    rs.x = 1.0;
    rs.y = 1.5;
    h.reset(rs);
    ScriptedGait g(terrain_aware_gait());
    g.reset(h);
    // into the walk, then to the phase wanted, a little into it
    REQUIRE(gait_steps(h, g, 400));
    Index guard = 0;
    while (h.double_support() == in_swing && guard++ < 400) REQUIRE(gait_steps(h, g, 1));
    REQUIRE(h.double_support() != in_swing);
    REQUIRE(gait_steps(h, g, 4));
    REQUIRE(h.double_support() != in_swing);
    // the robot stalls while the plan goes on
    REQUIRE(gait_steps(h, g, 12, true));
    const Eigen::Vector3d pelvis = h.base_pose().position;
    const double off = (g.planned_pelvis() - pelvis).norm();
    CHECK(off > 0.01);
    const int swing = 1 - h.stance_foot();
    const bool swing_up = in_swing && !h.foot(swing).contact;
    const Index steps = g.steps();
    const Eigen::Vector3d foothold = g.foothold();
    g.replan(h);
    INFO("the plan was " << off << " m away");
    CHECK((g.planned_pelvis() - pelvis).norm() < 1e-9);
    if (swing_up) {
      CHECK(g.steps() == steps);
      CHECK(g.foothold() == foothold);
    } else {
      CHECK(g.steps() >= steps);
    }
    // and the walk goes on from there
    const double x0 = h.base_pose().position.x();
    CHECK(gait_steps(h, g, 600));  // 3 s
    CHECK(g.steps() >= steps + 5);
    CHECK(h.base_pose().position.x() - x0 > 1.0);
  }
}

TEST_CASE("an environment's expert follows it without changing it, and labels its states") {
  SimVecEnvConfig c;
  c.n_envs = 4;
  c.seed = 5;
  c.curriculum.n_levels = 3;
  c.tile.length = 4;
  c.tile.width = 4;
  c.tile.start_platform = 1.0;
  c.spawn_noise = 0.4;
  c.task.episode_seconds = 0.5;  // restarts within the run
  SimVecEnvConfig cx = c;
  cx.expert = true;
  SimVecEnvConfig cs = cx;
  cs.expert_config.label_smoothing = 0.5;
  auto plain = make_harness_vec_env<float>(c);
  auto taught = make_harness_vec_env<float>(cx);
  auto smoothed = make_harness_vec_env<float>(cs);
  REQUIRE(plain.ok());
  REQUIRE(taught.ok());
  REQUIRE(smoothed.ok());
  CHECK_FALSE(plain.value()->has_expert());
  CHECK(taught.value()->has_expert());
  Rng r1(1), r2(1), r3(1);
  EnvBuffers<float> b1, b2, b3;
  plain.value()->reset(r1, b1);
  taught.value()->reset(r2, b2);
  smoothed.value()->reset(r3, b3);
  Matrix<float> labels(12, 4), a(12, 4), smoothed_labels(12, 4);
  CHECK_FALSE(plain.value()->expert_actions(labels));
  Matrix<float> wrong(12, 3);
  CHECK_FALSE(taught.value()->expert_actions(wrong));
  Rng noise(9);
  for (int t = 0; t < 40; ++t) {
    REQUIRE(taught.value()->expert_actions(labels));
    CHECK(labels.allFinite());
    // the same episodes with label_smoothing: half way to each task's last executed action
    REQUIRE(smoothed.value()->expert_actions(smoothed_labels));
    for (Index e = 0; e < 4; ++e) {
      const Vector<double>& last = smoothed.value()->task(e).state().action;
      for (Index i = 0; i < 12; ++i)
        CHECK(smoothed_labels(i, e) == doctest::Approx(0.5 * last(i) + 0.5 * labels(i, e)).epsilon(1e-5).scale(1.0));
    }
    for (Index e = 0; e < 4; ++e)
      for (Index i = 0; i < 12; ++i) a(i, e) = static_cast<float>(0.3 * noise.normal());
    plain.value()->step(a, r1, b1);
    taught.value()->step(a, r2, b2);
    smoothed.value()->step(a, r3, b3);
  }
  CHECK(b1.actor_obs == b2.actor_obs);
  CHECK(b1.reward == b2.reward);
  CHECK(b3.actor_obs == b2.actor_obs);
  // imitation needs the expert
  Rng rng(3);
  ActorCritic<float> model = make_actor_critic<float>(official_config(PolicyVariant::Base), rng);
  PpoConfig pc = official_ppo_config();
  pc.n_steps = 2;
  pc.imitation_coef = 1.0;
  CHECK_FALSE(make_on_policy_runner(model, *plain.value(), pc).ok());
  auto runner = make_on_policy_runner(model, *taught.value(), pc);
  REQUIRE(runner.ok());
  CHECK(runner.value().set_expert_share(0.5).ok());
  const IterationStats it = runner.value().iterate(rng);
  CHECK(it.update.status.ok());
  CHECK(it.update.imitation_loss > 0);
  const RolloutStorage<float>& st = runner.value().storage();
  REQUIRE(st.expert_actions.cols() == st.size());
  CHECK(st.expert_actions.allFinite());
}

TEST_CASE("expert configs out of range are refused") {
  SimVecEnvConfig c;
  c.expert = true;
  CHECK(validate(c).ok());
  c.expert_config.gait.speed = -1;
  CHECK_FALSE(make_harness_vec_env<float>(c).ok());
  GaitExpertConfig x;
  CHECK(validate(x).ok());
  x.replan_distance = 0;
  CHECK_FALSE(validate(x).ok());
  x.replan_distance = 0.1;
  x.max_heading_error = std::nan("");
  CHECK_FALSE(validate(x).ok());
  x.max_heading_error = 0.35;
  for (const double w : {-0.1, 0.5, std::nan("")}) {
    x.gait.lift_wait = w;
    CHECK_FALSE(validate(x).ok());
  }
  x.gait.lift_wait = 0.25;
  CHECK(validate(x).ok());
  for (const double w : {-1.0, 201.0, std::nan("")}) {
    x.label_bandwidth = w;
    CHECK_FALSE(validate(x).ok());
  }
  x.label_bandwidth = 20;
  CHECK(validate(x).ok());
  ExpertLabel l = ExpertLabel::Torque;
  CHECK(expert_label_from_string("targets", l));
  CHECK(l == ExpertLabel::Targets);
  CHECK(std::string(to_string(l)) == "targets");
  CHECK_FALSE(expert_label_from_string("pd", l));
  CHECK(l == ExpertLabel::Targets);
  CHECK(std::string(to_string(ExpertReplan::Continue)) == "continue");
  CHECK(std::string(to_string(ExpertReplan::Restart)) == "restart");
  ExpertReplan r = ExpertReplan::Restart;
  CHECK(expert_replan_from_string("continue", r));
  CHECK(r == ExpertReplan::Continue);
  CHECK_FALSE(expert_replan_from_string("resume", r));
  CHECK(r == ExpertReplan::Continue);
}
