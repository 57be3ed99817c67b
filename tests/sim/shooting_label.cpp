// SPDX-License-Identifier: BSD-3-Clause
// The expert's shooting label: the held action whose policy step ends nearest where the
// gait's own step ends. Its cost is checked against the two steps run independently here
// (the gait in command, the action held through the nominal PD), its Gauss-Newton against
// the cost's finite-difference gradient (a stationary point, far below the torque label's
// gradient), and label_after_delay against the previous action held for the delay by hand;
// and the benchmark's handover from a controller to the expert or the gait.

#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/reactive_gait.hpp"
#include "../support/flat_episode.hpp"
#include "../support/quiet_task.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

using namespace cmoe;

namespace {

using Action = Eigen::Matrix<double, 12, 1>;

GaitExpertConfig reactive_expert(ExpertLabel label) {
  GaitExpertConfig xc;
  xc.gait_kind = GaitKind::Reactive;
  xc.gait.speed = 0.5;
  xc.label = label;
  return xc;
}

// where the gait's own policy step from `sim` ends (its gait a copy of `gait`)
void gait_step_end(const KinematicHarness& sim, const WalkingGait& gait, const RobotDescription& robot,
                   Action& q, Action& qd) {
  KinematicHarness s = sim;
  WalkingGait g = gait;
  JointCommand cmd = JointCommand::zeros(12);
  for (Index k = 0; k < robot.decimation; ++k) {
    g.command(s, cmd);
    s.set_joint_command(cmd);
    s.step();
  }
  s.joint_positions(q);
  s.joint_velocities(qd);
}

// where holding `a` through the nominal PD for `steps` physics steps from `sim` ends; `x`,
// when given, observes every physics step as it would in the task
KinematicHarness held_end(const KinematicHarness& sim, const RobotDescription& robot, const Action& a, Index steps,
                          GaitExpert<KinematicHarness>* x = nullptr) {
  KinematicHarness s = sim;
  JointCommand cmd = JointCommand::zeros(12);
  for (Index i = 0; i < 12; ++i) {
    const JointSpec& j = robot.joints[static_cast<std::size_t>(i)];
    cmd.q(i) = j.default_position + robot.action_scale * a(i);
    cmd.kp(i) = j.kp;
    cmd.kd(i) = j.kd;
  }
  for (Index k = 0; k < steps; ++k) {
    if (x != nullptr) x->observe(s);
    s.set_joint_command(cmd);
    s.step();
  }
  return s;
}

double cost_by_hand(const KinematicHarness& sim, const WalkingGait& gait, const RobotDescription& robot, const Action& a) {
  Action qg, qdg, q, qd;
  gait_step_end(sim, gait, robot, qg, qdg);
  const KinematicHarness s = held_end(sim, robot, a, robot.decimation);
  s.joint_positions(q);
  s.joint_velocities(qd);
  const double T = 0.5 * robot.policy_dt();
  return (q - qg).squaredNorm() + T * T * (qd - qdg).squaredNorm();
}

}  // namespace

TEST_CASE("shooting labels: the held action whose step ends nearest the gait's, a stationary point of that cost") {
  const RobotDescription robot = g1_description();
  test::FlatEpisode e;
  KinematicHarness& sim = e.sim;
  LocomotionTask<KinematicHarness>& task = e.task;
  Rng& rng = e.rng;
  GaitExpert<KinematicHarness> shooting(reactive_expert(ExpertLabel::Shooting));
  shooting.reset(sim);
  const double x0 = sim.base_pose().position.x();
  Vector<double> a(12), torque(12);
  std::vector<double> cost_ratio, gradient_ratio;
  StepOutcome o;
  for (int t = 0; t < 200 && !(o.terminated || o.truncated); ++t) {  // 4 s
    shooting.label(sim, robot, a);
    if (t % 10 == 5) {
      // the reactive gait's labels depend on the state alone: a fresh expert's torque label
      GaitExpert<KinematicHarness> tx(reactive_expert(ExpertLabel::Torque));
      tx.reset(sim);
      tx.label(sim, robot, torque);
      const Action as = a, at = torque;
      // the expert's cost is the two steps' distance, run here independently
      const double cs = shooting.shooting_cost(sim, robot, as), ct = shooting.shooting_cost(sim, robot, at);
      CHECK(cs == doctest::Approx(cost_by_hand(sim, shooting.teacher(), robot, as)).epsilon(1e-9));
      CHECK(ct == doctest::Approx(cost_by_hand(sim, shooting.teacher(), robot, at)).epsilon(1e-9));
      CHECK(cs <= ct);
      cost_ratio.push_back(cs / ct);
      // the cost's gradient by central differences, at either label (its squared norm)
      auto gradient_sq = [&](const Action& at_label) {
        const double h = 1e-4;
        double g2 = 0;
        for (Index j = 0; j < 12; ++j) {
          Action p = at_label, m = at_label;
          p(j) += h;
          m(j) -= h;
          g2 += std::pow((shooting.shooting_cost(sim, robot, p) - shooting.shooting_cost(sim, robot, m)) / (2 * h), 2);
        }
        return g2;
      };
      gradient_ratio.push_back(std::sqrt(gradient_sq(as) / gradient_sq(at)));
    }
    o = task.step_with_commands(sim, a, [&](const KinematicHarness& h, JointCommand&) { shooting.observe(h); }, rng);
  }
  const double d = sim.base_pose().position.x() - x0;
  REQUIRE(cost_ratio.size() >= 15);
  std::sort(cost_ratio.begin(), cost_ratio.end());
  std::sort(gradient_ratio.begin(), gradient_ratio.end());
  const double cost_median = cost_ratio[cost_ratio.size() / 2], gradient_median = gradient_ratio[gradient_ratio.size() / 2];
  MESSAGE("shooting labels as actions, 4 s: " << d << " m; their cost over the torque label's, median "
                                              << cost_median << "; the gradient's norm, median " << gradient_median
                                              << ", largest " << gradient_ratio.back());
  // the held action's step ends nearer the gait's, at a minimum of that distance
  CHECK(cost_median < 0.95);
  CHECK(gradient_median < 0.05);
  // and the labels walk the task
  CHECK_FALSE(o.terminated);
  CHECK(d > 1.2);
}

TEST_CASE("label_after_delay: the label is worked out where the previous action's delayed part leaves the robot") {
  const RobotDescription robot = g1_description();
  test::FlatEpisode e;
  KinematicHarness& sim = e.sim;
  LocomotionTask<KinematicHarness>& task = e.task;
  Rng& rng = e.rng;
  for (const ExpertLabel kind : {ExpertLabel::Torque, ExpertLabel::Shooting}) {
    CAPTURE(to_string(kind));
    GaitExpertConfig plain = reactive_expert(kind), delayed = plain;
    delayed.label_after_delay = true;
    GaitExpert<KinematicHarness> walker(plain);
    walker.reset(sim);
    KinematicHarness s = sim;
    LocomotionTask<KinematicHarness> tk = task;
    Rng r = rng;
    Vector<double> a(12), b(12), c(12);
    for (int t = 0; t < 60; ++t) {  // into the walk
      walker.label(s, robot, a);
      tk.step_with_commands(s, a, [&](const KinematicHarness& h, JointCommand&) { walker.observe(h); }, r);
    }
    const Vector<double> previous = tk.state().action;
    for (const Index delay : {Index{1}, Index{3}}) {
      CAPTURE(delay);
      GaitExpert<KinematicHarness> x(delayed);
      x.reset(s);
      x.label(s, robot, b, &previous, delay);
      // by hand: the previous action held for the delay, an expert following it, then its
      // plain label from there
      GaitExpert<KinematicHarness> y(plain);
      y.reset(s);
      const KinematicHarness after = held_end(s, robot, previous, delay, &y);
      y.label(after, robot, c);
      CHECK((b - c).cwiseAbs().maxCoeff() < 1e-12);
      // which is not the label at the step's start
      GaitExpert<KinematicHarness> z(plain);
      z.reset(s);
      z.label(s, robot, c, &previous, delay);  // (the delay unused without label_after_delay)
      CHECK((b - c).cwiseAbs().maxCoeff() > 1e-3);
    }
    // no delay, or no previous action: the plain label
    GaitExpert<KinematicHarness> x(delayed), z(plain);
    x.reset(s);
    z.reset(s);
    x.label(s, robot, b, &previous, 0);
    z.label(s, robot, c);
    CHECK(b == c);
    x.label(s, robot, b, nullptr, 2);
    CHECK(b == c);
  }
}

TEST_CASE("the task reports its episode's action delay, and the benchmark's expert labels after it") {
  const RobotDescription robot = g1_description();
  TaskConfig tc = test::quiet_task_config();
  tc.action_delay_max = 3;
  KinematicHarness sim;
  LocomotionTask<KinematicHarness> task{tc, robot};
  REQUIRE(task.bind(sim).ok());
  Rng rng(9);
  std::set<Index> seen;
  EpisodeSpec sp;
  sp.x = 1.0;
  sp.y = 1.5;
  for (int e = 0; e < 40; ++e) {
    task.reset(sim, sp, rng);
    const Index d = task.action_delay();
    CHECK(d >= 0);
    CHECK(d <= 3);
    seen.insert(d);
  }
  CHECK(seen.size() == 4);
  // the benchmark's labels with and without label_after_delay, shooting labels: the robots
  // walk otherwise (the option and the delay reach the expert)
  BenchmarkConfig c;
  c.robots = 4;
  c.seconds = 6;
  c.threads = 1;
  c.terrains = {TerrainType::Flat};
  GaitExpertConfig xc = reactive_expert(ExpertLabel::Shooting);
  const auto plain = run_benchmark_expert(c, xc);
  xc.label_after_delay = true;
  const auto delayed = run_benchmark_expert(c, xc);
  REQUIRE(plain.ok());
  REQUIRE(delayed.ok());
  int differ = 0;
  for (std::size_t r = 0; r < 4; ++r)
    differ += delayed.value().terrains.at(0).episodes.at(r).progress != plain.value().terrains.at(0).episodes.at(r).progress;
  CHECK(differ > 0);
  MESSAGE("shooting labels, flat, 6 s: " << plain.value().terrains.at(0).mean_distance << " m; after the delay "
                                         << delayed.value().terrains.at(0).mean_distance << " m");
  CHECK(delayed.value().terrains.at(0).mean_distance > 1.5);
  // out of range
  xc.shooting_iterations = 0;
  CHECK_FALSE(validate(xc).ok());
  xc.shooting_iterations = 11;
  CHECK_FALSE(validate(xc).ok());
  ExpertLabel l = ExpertLabel::Torque;
  CHECK(expert_label_from_string("shooting", l));
  CHECK(l == ExpertLabel::Shooting);
  CHECK(std::string(to_string(l)) == "shooting");
}

TEST_CASE("a controller's robots handed over to the expert (its labels) or the gait, from the states the controller left") {
  BenchmarkConfig c;
  c.robots = 4;
  c.seconds = 8;
  c.threads = 1;
  c.terrains = {TerrainType::Flat};
  GaitExpertConfig xc = reactive_expert(ExpertLabel::Torque);
  const auto zero = [](Index) { return zero_controller(); };
  const auto expert = run_benchmark_expert(c, xc);
  const auto at_start = run_benchmark_handover(c, zero, xc, 0.0);
  const auto never = run_benchmark_handover(c, zero, xc, c.seconds);
  const auto standing = run_benchmark(c, zero);
  const auto later = run_benchmark_handover(c, zero, xc, 2.0);
  REQUIRE(expert.ok());
  REQUIRE(at_start.ok());
  REQUIRE(never.ok());
  REQUIRE(standing.ok());
  REQUIRE(later.ok());
  const auto& e = expert.value().terrains.at(0).episodes;
  const auto& s = standing.value().terrains.at(0).episodes;
  for (std::size_t r = 0; r < 4; ++r) {
    // handed over at the start: the expert's run; never: the controller's
    CHECK(at_start.value().terrains.at(0).episodes.at(r).progress == e.at(r).progress);
    CHECK(never.value().terrains.at(0).episodes.at(r).progress == s.at(r).progress);
  }
  // the zero action stands for 2 s, and the expert walks the robots on from there, otherwise
  // than from the start
  const double d_expert = expert.value().terrains.at(0).mean_distance, d_later = later.value().terrains.at(0).mean_distance,
               d_standing = standing.value().terrains.at(0).mean_distance;
  MESSAGE("flat, 8 s: the expert " << d_expert << " m; the zero action " << d_standing << " m; the zero action for 2 s, then the expert "
                                   << d_later << " m");
  CHECK(std::abs(d_standing) < 0.5);
  CHECK(d_later > 1.0);
  int differ = 0;
  for (std::size_t r = 0; r < 4; ++r) differ += later.value().terrains.at(0).episodes.at(r).progress != e.at(r).progress;
  CHECK(differ > 0);
  // the tilt at the handover: none where there was no handover (at the start, or never), that
  // of a standing robot after 2 s of the zero action (the default pose holds the pelvis pitched
  // by 0.06-0.15 rad), and a leaning robot's after a second of its hips bent
  for (std::size_t r = 0; r < 4; ++r) {
    CHECK(at_start.value().terrains.at(0).episodes.at(r).handover_tilt == -1);
    CHECK(never.value().terrains.at(0).episodes.at(r).handover_tilt == -1);
    const double t = later.value().terrains.at(0).episodes.at(r).handover_tilt;
    CHECK(t >= 0);
    CHECK(t < 0.2);
  }
  const auto bend = [](Index) {
    return [](const Matrix<float>& obs, Matrix<float>& actions) {
      actions.setZero(12, obs.cols());
      actions.row(0).setConstant(-2.0f);  // (the left hip's pitch, 0.5 rad at the action scale of 0.25)
      actions.row(6).setConstant(-2.0f);  // (the right's)
    };
  };
  BenchmarkConfig c1 = c;
  c1.seconds = 2;
  const auto leaning = run_benchmark_handover(c1, bend, xc, 1.0);
  REQUIRE(leaning.ok());
  for (std::size_t r = 0; r < 4; ++r) {
    const double t = leaning.value().terrains.at(0).episodes.at(r).handover_tilt;
    MESSAGE("robot " << r << " after 1 s of the hips bent: tilt " << t << " at the handover");
    CHECK(t > 0.3);
  }
  // handed over to the gait itself at the physics rate: at the start its own run, never the
  // controller's, after 2 s of standing it walks on
  ScriptedGaitConfig g;
  g.speed = 0.5;
  const auto gait = run_benchmark_scripted(c, g, {}, GaitKind::Reactive);
  const auto g_start = run_benchmark_handover(c, zero, g, GaitKind::Reactive, 0.0);
  const auto g_never = run_benchmark_handover(c, zero, g, GaitKind::Reactive, c.seconds);
  const auto g_later = run_benchmark_handover(c, zero, g, GaitKind::Reactive, 2.0);
  REQUIRE(gait.ok());
  REQUIRE(g_start.ok());
  REQUIRE(g_never.ok());
  REQUIRE(g_later.ok());
  for (std::size_t r = 0; r < 4; ++r) {
    CHECK(g_start.value().terrains.at(0).episodes.at(r).progress == gait.value().terrains.at(0).episodes.at(r).progress);
    CHECK(g_never.value().terrains.at(0).episodes.at(r).progress == s.at(r).progress);
  }
  MESSAGE("the zero action for 2 s, then the reactive gait: " << g_later.value().terrains.at(0).mean_distance << " m (from the start "
                                                              << gait.value().terrains.at(0).mean_distance << " m)");
  CHECK(g_later.value().terrains.at(0).mean_distance > 1.0);
  CHECK_FALSE(run_benchmark_handover(c, zero, g, GaitKind::Reactive, c.seconds + 1).ok());
  // out of range
  CHECK_FALSE(run_benchmark_handover(c, zero, xc, -1.0).ok());
  CHECK_FALSE(run_benchmark_handover(c, zero, xc, c.seconds + 1).ok());
  CHECK_FALSE(run_benchmark_handover(c, {}, xc, 1.0).ok());
}
