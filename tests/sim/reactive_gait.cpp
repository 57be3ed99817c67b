// SPDX-License-Identifier: BSD-3-Clause
// The reactive gait on the kinematic harness: it walks flat ground and a runway for a whole
// episode; its command is a function of the simulator's state (two gaits with different pasts
// give the same command at the same state, bit for bit, where the scripted gait's do not); it
// takes over a walk the scripted gait began, at any phase; it runs through the benchmark, and so
// do its labels as actions (run_benchmark_expert); as the imitation expert its labels walk the
// task and depend on the state alone; in double
// support it pulls back a pelvis pushed beyond the wait's end; and it steps off from a pelvis
// leaning out over its feet; after a late lift it starts the pelvis from rest; and with
// swing_floor it does not put the swing foot down short on a slope's crest; with reactive_aware it
// climbs stairs, its command still a function of the state; and with step_extension it steps onto
// a tread where the most level foothold within max_step straddles the riser.

#include "cmoe/core/rng.hpp"
#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/reactive_gait.hpp"
#include "cmoe/terrain/generators.hpp"
#include "../support/flat_episode.hpp"
#include "../support/quiet_task.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>

using namespace cmoe;

namespace {  // (names of their own: the unity build shares a translation unit with the other sim/ tests)

struct ReactiveWalk {
  double distance = 0, max_tilt = 0;
  Index illegal = 0, touchdowns = 0;
};

KinematicHarness standing_harness(std::shared_ptr<const Heightfield> terrain = nullptr) {
  KinematicHarness h;
  if (terrain) REQUIRE(h.set_terrain(terrain).ok());
  ResetSpec rs;
  rs.x = 1.0;
  rs.y = 1.5;
  h.reset(rs);
  return h;
}

struct NoStepHook {
  void operator()(const KinematicHarness&) const {}
};

// `seconds` of gait g commanding harness h from where it is, up to a fall; on_step(h) after
// every physics step
template <class Gait, class OnStep = NoStepHook>
ReactiveWalk walk_reactive(KinematicHarness& h, Gait& g, double seconds, OnStep on_step = {}) {
  JointCommand cmd = JointCommand::zeros(12);
  ReactiveWalk w;
  const double x0 = h.base_pose().position.x();
  const Index t0 = h.events().touchdowns;
  const Index n = static_cast<Index>(std::lround(seconds / h.physics_dt()));
  for (Index i = 0; i < n; ++i) {
    g.command(h, cmd);
    h.set_joint_command(cmd);
    h.step();
    on_step(static_cast<const KinematicHarness&>(h));
    w.max_tilt = std::max(w.max_tilt, projected_gravity_wxyz(h.base_pose().quat_wxyz).head<2>().norm());
    w.illegal = std::max(w.illegal, h.illegal_contacts());
    if (w.illegal > 0 || w.max_tilt > 0.84) break;
  }
  w.distance = h.base_pose().position.x() - x0;
  w.touchdowns = h.events().touchdowns - t0;
  return w;
}

// Walks h for `steps` physics steps with `walked`, and every `every` steps asks a copy of
// `fresh_at_start` (reset at the same start, never run since) for its command at the state:
// returns (commands compared, bit-identical ones)
template <class Gait>
std::pair<int, int> same_commands(KinematicHarness& h, Gait& walked, const Gait& fresh_at_start, int steps, int every) {
  JointCommand a = JointCommand::zeros(12), b = JointCommand::zeros(12);
  int compared = 0, equal = 0;
  for (int i = 0; i < steps; ++i) {
    walked.command(h, a);
    if (i % every == every - 1) {
      Gait f = fresh_at_start;  // (its command may change what it holds: a copy each time)
      f.command(h, b);
      ++compared;
      if (a.tau_ff == b.tau_ff && a.q == b.q && a.qd == b.qd) ++equal;
    }
    h.set_joint_command(a);
    h.step();
  }
  return {compared, equal};
}

// the benchmark on four flat runways for 10 s, one thread
BenchmarkConfig four_flat_runways() {
  BenchmarkConfig c;
  c.robots = 4;
  c.threads = 1;
  c.seconds = 10;
  c.terrains = {TerrainType::Flat};
  return c;
}

}  // namespace

TEST_CASE("the reactive gait walks flat ground and a flat runway for a whole episode") {
  for (const bool runway : {false, true}) {
    Rng r(1);
    KinematicHarness h =
        standing_harness(runway ? std::make_shared<Heightfield>(make_runway(TerrainType::Flat, 0.0, r).field) : nullptr);
    ReactiveGait g;
    g.reset(h);
    const ReactiveWalk w = walk_reactive(h, g, 20.0);
    INFO((runway ? "runway" : "plane") << ": " << w.distance << " m, " << w.touchdowns << " touchdowns, tilt " << w.max_tilt);
    CHECK(w.illegal == 0);
    CHECK(w.max_tilt < 0.2);
    // 0.5 m/s nominal: most of it over 20 s, a step of 0.2 m at a time
    CHECK(w.distance > 8.0);
    CHECK(w.touchdowns >= 40);
  }
}

TEST_CASE("the reactive gait's command is a function of the state, the scripted gait's is not") {
  // one gait of each kind walks 3 s; a second, reset at the same start (the same heading) but
  // never run since, is asked at the states the walk passes through
  for (const GaitKind kind : {GaitKind::Reactive, GaitKind::Scripted}) {
    KinematicHarness h = standing_harness();
    WalkingGait walked(ScriptedGaitConfig{}, kind), fresh(ScriptedGaitConfig{}, kind);
    walked.reset(h);
    fresh.reset(h);
    const WalkingGait fresh_at_start = fresh;
    const std::pair<int, int> n = same_commands(h, walked, fresh_at_start, 600, 50);
    const int compared = n.first, equal = n.second;  // (not a structured binding: INFO captures them)
    INFO(std::string(to_string(kind)) << ": " << equal << " of " << compared << " commands equal");
    if (kind == GaitKind::Reactive) {
      CHECK(equal == compared);
    } else {
      CHECK(equal == 0);  // its clock and plan are not in the state
    }
    CHECK(h.base_pose().position.x() > 1.5);  // (it walked, from x = 1)
  }
}

TEST_CASE("the reactive gait takes over a walk the scripted gait began, at any phase") {
  for (const double handover : {0.9, 1.23, 1.57, 2.01}) {
    KinematicHarness h = standing_harness();
    ScriptedGait s;
    s.reset(h);
    const ReactiveWalk before = walk_reactive(h, s, handover);
    REQUIRE(before.illegal == 0);
    ReactiveGait g;
    g.reset(h);
    const ReactiveWalk w = walk_reactive(h, g, 10.0);
    INFO("taken over at " << handover << " s: " << w.distance << " m, tilt " << w.max_tilt);
    CHECK(w.illegal == 0);
    CHECK(w.max_tilt < 0.2);
    CHECK(w.distance > 4.0);
  }
}

TEST_CASE("the reactive gait in the benchmark, and what it reads") {
  const BenchmarkConfig c = four_flat_runways();
  const auto rep = run_benchmark_scripted(c, ScriptedGaitConfig{}, {}, GaitKind::Reactive);
  REQUIRE(rep.ok());
  const TerrainResult& t = rep.value().terrains.at(0);
  MESSAGE("reactive gait, flat, 10 s: success " << t.success_rate << ", " << t.mean_distance << " m");
  CHECK(t.success_rate >= 0.75);
  CHECK(t.mean_distance > 3.0);

  // the reading: single support on one foot with the other in the air, its phase inside the
  // window, and a foothold a step ahead of the stance foot
  KinematicHarness h = standing_harness();
  ReactiveGait g;
  g.reset(h);
  JointCommand cmd = JointCommand::zeros(12);
  int singles = 0;
  for (int i = 0; i < 400; ++i) {
    g.command(h, cmd);
    const ReactiveGait::Reading& r = g.reading();
    if (r.single && !h.foot(1 - r.stance).contact) {
      ++singles;
      CHECK(h.foot(r.stance).contact);
      CHECK(r.phase > -0.1);
      CHECK(r.phase < 1.5);
      const double ahead = (g.foothold() - h.foot(r.stance).position).x();
      CHECK(ahead == doctest::Approx(g.config().step_length).epsilon(0.05));
    }
    h.set_joint_command(cmd);
    h.step();
  }
  CHECK(singles > 100);
}

TEST_CASE("the reactive expert's labels walk the task and depend on the state alone") {
  const RobotDescription robot = g1_description();
  GaitExpertConfig xc;
  xc.gait_kind = GaitKind::Reactive;
  xc.gait.speed = 0.5;
  REQUIRE(validate(xc).ok());
  test::FlatEpisode e;
  KinematicHarness& sim = e.sim;
  LocomotionTask<KinematicHarness>& task = e.task;
  Rng& rng = e.rng;
  GaitExpert<KinematicHarness> follows(xc), fresh(xc);
  follows.reset(sim);
  fresh.reset(sim);
  const GaitExpert<KinematicHarness> fresh_at_start = fresh;
  const double x0 = sim.base_pose().position.x();
  Vector<double> a(12), b(12);
  int compared = 0, equal = 0;
  StepOutcome o;
  for (int t = 0; t < 250 && !(o.terminated || o.truncated); ++t) {  // 5 s
    follows.label(sim, robot, a);
    if (t % 25 == 24) {
      GaitExpert<KinematicHarness> f = fresh_at_start;
      f.label(sim, robot, b);
      ++compared;
      if (a == b) ++equal;
    }
    o = task.step_with_commands(sim, a, [&](const KinematicHarness& h, JointCommand&) { follows.observe(h); }, rng);
  }
  const double d = sim.base_pose().position.x() - x0;
  MESSAGE("the reactive expert's labels as actions, 5 s: " << d << " m; " << equal << " of " << compared
                                                            << " labels equal to a fresh expert's");
  CHECK_FALSE(o.terminated);
  CHECK(d > 1.5);
  CHECK(equal == compared);
  CHECK(follows.restarts() == 0);
  CHECK(follows.teacher().kind() == GaitKind::Reactive);
}

TEST_CASE("the benchmark with the reactive expert's labels as actions") {
  BenchmarkConfig c = four_flat_runways();
  GaitExpertConfig xc;
  xc.gait_kind = GaitKind::Reactive;
  const auto rep = run_benchmark_expert(c, xc);
  REQUIRE(rep.ok());
  const TerrainResult& t = rep.value().terrains.at(0);
  // the zero action on the same runways and spawn points stands
  const auto zero = run_benchmark(c, [](Index) { return zero_controller(); });
  REQUIRE(zero.ok());
  const TerrainResult& z = zero.value().terrains.at(0);
  MESSAGE("the reactive expert's labels, flat, 10 s: success " << t.success_rate << ", " << t.mean_distance
                                                               << " m; the zero action " << z.mean_distance << " m");
  CHECK(t.success_rate >= 0.75);
  CHECK(t.mean_distance > 3.0);
  CHECK(std::abs(z.mean_distance) < 0.5);
  // each robot's labels depend on its own state alone: the same report on two threads
  c.threads = 2;
  const auto two = run_benchmark_expert(c, xc);
  REQUIRE(two.ok());
  for (std::size_t r = 0; r < t.episodes.size(); ++r) {
    CHECK(two.value().terrains.at(0).episodes.at(r).progress == t.episodes.at(r).progress);
    CHECK(two.value().terrains.at(0).episodes.at(r).end == t.episodes.at(r).end);
  }
  // the action delay reaches the task: without it the robots walk otherwise
  c.action_delay_max = 0;
  const auto prompt = run_benchmark_expert(c, xc);
  REQUIRE(prompt.ok());
  int differ = 0;
  for (std::size_t r = 0; r < t.episodes.size(); ++r)
    differ += prompt.value().terrains.at(0).episodes.at(r).progress != t.episodes.at(r).progress ? 1 : 0;
  CHECK(differ > 0);
  // so does the label's kind: the gait's targets through the PD walk otherwise than its torques
  GaitExpertConfig targets = xc;
  targets.label = ExpertLabel::Targets;
  targets.label_bandwidth = 40;
  const auto by_targets = run_benchmark_expert(c, targets);
  REQUIRE(by_targets.ok());
  differ = 0;
  for (std::size_t r = 0; r < t.episodes.size(); ++r)
    differ += by_targets.value().terrains.at(0).episodes.at(r).progress != prompt.value().terrains.at(0).episodes.at(r).progress ? 1 : 0;
  CHECK(differ > 0);
  // a configuration out of range is refused by name
  xc.label_smoothing = 2;
  const auto bad = run_benchmark_expert(c, xc);
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().message().find("label_smoothing") != std::string::npos);
}

TEST_CASE("gait kinds by name") {
  GaitKind k = GaitKind::Scripted;
  CHECK(gait_kind_from_string("reactive", k));
  CHECK(k == GaitKind::Reactive);
  CHECK(gait_kind_from_string("scripted", k));
  CHECK(k == GaitKind::Scripted);
  CHECK_FALSE(gait_kind_from_string("clocked", k));
  CHECK(std::string(to_string(GaitKind::Reactive)) == "reactive");
}

TEST_CASE("in double support the reactive gait pulls back a pelvis that has gone beyond the wait's end") {
  // errors in the joints (here torques of kp times N(0, 0.05 rad), drawn again every policy
  // step) push the pelvis about while it waits for its sideways shift; where they push it
  // beyond the wait's end (kWait = 0.03 m past window_back over the front foot) the command
  // moves it back, at most at 0.3 m/s, and nowhere else
  int pulled = 0, waits = 0;
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    KinematicHarness h = standing_harness();
    ReactiveGait g;
    g.reset(h);
    Rng rng(seed);
    JointCommand cmd = JointCommand::zeros(12);
    Vector<double> n = Vector<double>::Zero(12);
    for (int i = 0; i < 1000; ++i) {
      if (i % 4 == 0)
        for (Index j = 0; j < 12; ++j) n(j) = 0.05 * h.robot().joints[static_cast<std::size_t>(j)].kp * rng.normal();
      g.command(h, cmd);
      const ReactiveGait::Reading& r = g.reading();
      if (!r.single) {
        ++waits;
        // the pelvis the command read (the plan less its one step) past the wait's end
        const double past = g.planned_pelvis().x() - r.velocity.x() * h.physics_dt() - h.foot(r.stance).position.x() -
                            g.config().window_back - 0.03;
        INFO("seed " << seed << ", step " << i << ": " << past << " m past the wait's end, commanded " << r.velocity.x()
                     << " m/s");
        if (past > 1e-9) {
          ++pulled;
          CHECK(r.velocity.x() < 0);
          CHECK(r.velocity.x() >= -0.3);
        } else if (past < -1e-9) {
          CHECK(r.velocity.x() >= 0);
        }
      }
      cmd.tau_ff += n;
      h.set_joint_command(cmd);
      h.step();
      if (h.illegal_contacts() > 0 || projected_gravity_wxyz(h.base_pose().quat_wxyz).head<2>().norm() > 0.84) break;
    }
  }
  MESSAGE("double-support commands " << waits << ", of them past the wait's end " << pulled);
  CHECK(waits > 300);
  CHECK(pulled > 5);
}

TEST_CASE("the reactive gait lifts a foot and walks from a pelvis leaning out over its feet") {
  // both feet side by side and the pelvis 0.09-0.21 m ahead of them (the legs inclined back,
  // the feet flat): the phase is past the window, where the swing's profile comes down. The
  // pelvis waits halfway across the stance foot's window for the lift, so the swing begins;
  // without that it ran on over the toes with both feet down
  for (const double hip_pitch : {0.0, 0.1, 0.15, 0.2}) {
    KinematicHarness h;
    ResetSpec rs;
    rs.x = 1.0;
    rs.y = 1.5;
    rs.q = Vector<double>::Zero(12);
    for (int k = 0; k < 2; ++k) {
      rs.q(6 * k + 0) = hip_pitch;
      rs.q(6 * k + 3) = 0.3;
      rs.q(6 * k + 4) = -(hip_pitch + 0.3);
    }
    h.reset(rs);
    const double ahead = h.base_pose().position.x() - h.foot(0).position.x();
    ReactiveGait g;
    g.reset(h);
    const ReactiveWalk w = walk_reactive(h, g, 3.0);
    INFO("hip pitch " << hip_pitch << ", pelvis " << ahead << " m ahead of the feet: " << w.distance << " m, " << w.touchdowns
                      << " touchdowns, tilt " << w.max_tilt << ", illegal contacts " << w.illegal);
    CHECK(ahead > 0.08);
    CHECK(w.illegal == 0);
    CHECK(w.max_tilt < 0.2);
    CHECK(w.touchdowns >= 6);
    CHECK(w.distance > 0.9);
  }
}

TEST_CASE("after a late lift the reactive gait starts the pelvis from rest as the swing foot comes over") {
  // the pelvis at rest halfway across the left foot's window, inset over it; the right foot a
  // step behind (0.15 or 0.2 m) and off the ground: the state a lift the pelvis waited for
  // leaves (a foot that lifted on time would be at the stance foot by now). The pelvis starts
  // slowly and speeds up as the swing foot catches up (never slowing by more than 0.01 m/s on
  // the way); it used to be sent on at `speed` at once
  const ScriptedGaitConfig c;
  const double window = c.window_front - c.window_back;
  for (const double behind : {0.15, 0.2}) {
    KinematicHarness stand = standing_harness();
    const LegGeometry geo = stand.leg_geometry();
    Eigen::Matrix<double, 12, 1> q0;
    stand.joint_positions(q0);
    LegFrames L;
    leg_forward_kinematics(geo, 1, q0.data(), L);
    const double fx = -(c.window_back + 0.5 * window);  // the left foot's frame behind the pelvis
    const double fz = L.foot.z() + 0.05;                 // (the pelvis lower than standing: the rear leg reaches)
    ResetSpec rs;
    rs.x = 1.0;
    rs.y = 1.5;
    rs.q = Vector<double>::Zero(12);
    double q[6];
    CHECK(leg_inverse_kinematics(geo, 1, Eigen::Vector3d(fx, c.inset, fz), 0, 0, q, 50) < 1e-6);
    for (int i = 0; i < 6; ++i) rs.q(i) = q[i];
    CHECK(leg_inverse_kinematics(geo, -1, Eigen::Vector3d(fx - behind, c.inset - c.step_width, fz + 0.01), 0, 0, q, 50) < 1e-6);
    for (int i = 0; i < 6; ++i) rs.q(6 + i) = q[i];
    KinematicHarness h;
    h.reset(rs);
    REQUIRE(h.foot(0).contact);
    REQUIRE_FALSE(h.foot(1).contact);
    ReactiveGait g;
    g.reset(h);
    JointCommand cmd = JointCommand::zeros(12);
    g.command(h, cmd);
    INFO("right foot " << behind << " m behind the left, phase " << g.reading().phase << ": first command "
                       << g.reading().velocity.x() << " m/s");
    CHECK(g.reading().single);
    CHECK(g.reading().stance == 0);
    CHECK(g.reading().phase == doctest::Approx(0.5).epsilon(0.02));
    CHECK(g.reading().velocity.x() < 0.5 * c.speed);
    // on to the landing the command grows, and it reaches the speed
    double last = g.reading().velocity.x(), top = last;
    bool fell_back = false;
    const Index touchdowns = h.events().touchdowns;
    for (int i = 0; i < 200 && h.events().touchdowns == touchdowns; ++i) {
      h.set_joint_command(cmd);
      h.step();
      g.command(h, cmd);
      if (g.reading().velocity.x() < last - 0.01) fell_back = true;
      last = g.reading().velocity.x();
      top = std::max(top, last);
    }
    CHECK_FALSE(fell_back);
    CHECK(top == doctest::Approx(c.speed));
    // and the walk goes on
    const ReactiveWalk w = walk_reactive(h, g, 3.0);
    INFO("then " << w.distance << " m, " << w.touchdowns << " touchdowns, tilt " << w.max_tilt);
    CHECK(w.illegal == 0);
    CHECK(w.max_tilt < 0.2);
    CHECK(w.touchdowns >= 6);
    CHECK(w.distance > 0.9);
  }
}

TEST_CASE("with swing_floor the reactive gait does not step short over a slope's crest") {
  // the slope runway at difficulty 0.5 (10 deg): up over x = 2-8 m, level to 9 m, down to 15 m;
  // the training task's speed. Without the floor the swing's descent aims at the lower foothold's
  // level from above the crest and the foot comes down on the crest, a step of a few centimetres
  struct Crossing {
    int short_steps = 0, steps = 0;
    double x = 0;
  };
  auto cross = [](double floor, std::uint64_t seed) {
    ScriptedGaitConfig c;
    c.speed = 0.7;
    c.swing_speed = 3.0;
    c.swing_floor = floor;
    REQUIRE(validate(c).ok());
    Rng trng(seed);
    KinematicHarness h = standing_harness(std::make_shared<Heightfield>(make_runway(TerrainType::Slope, 0.5, trng).field));
    ReactiveGait g(c);
    g.reset(h);
    std::array<bool, 2> was{{true, true}};
    Crossing out;
    walk_reactive(h, g, 20.0, [&](const KinematicHarness& s) {
      for (int k = 0; k < 2; ++k) {
        const bool now = s.foot(k).contact;
        const double x = s.foot(k).position.x();
        if (now && !was[static_cast<std::size_t>(k)] && s.foot(1 - k).contact && x > 8.5 && x < 11) {
          ++out.steps;
          if (x - s.foot(1 - k).position.x() < 0.1) ++out.short_steps;
        }
        was[static_cast<std::size_t>(k)] = now;
      }
    });
    out.x = h.base_pose().position.x();
    return out;
  };
  int short_without = 0, short_with = 0, past_with = 0, steps_with = 0;
  for (std::uint64_t seed : {100u, 101u, 103u}) {
    const Crossing a = cross(0.0, seed), b = cross(0.02, seed);
    MESSAGE("runway " << seed << ": without the floor " << a.short_steps << " short of " << a.steps << " steps over the crest, to x "
                      << a.x << "; with it " << b.short_steps << " of " << b.steps << ", to x " << b.x);
    short_without += a.short_steps;
    short_with += b.short_steps;
    steps_with += b.steps;
    past_with += b.x > 11 ? 1 : 0;
  }
  CHECK(short_without >= 3);
  CHECK(steps_with >= 15);
  CHECK(short_with == 0);
  CHECK(past_with >= 2);

  ScriptedGaitConfig bad;
  bad.swing_floor = bad.clearance;
  CHECK_FALSE(validate(bad).ok());
  CHECK(set_gait_parameter(bad, "swing_floor", 0.01).ok());
  CHECK(bad.swing_floor == 0.01);
}

TEST_CASE("with reactive_aware the reactive gait climbs stairs, and its command is still a function of the state") {
  // stairs-up runways at difficulty 0.5 (risers of about 0.14 m, treads of about 0.3 m), the
  // training task's speed; the flat-ground reactive gait falls at the first riser
  ScriptedGaitConfig aware;
  aware.speed = 0.7;
  aware.swing_speed = 3.0;
  aware.reactive_aware = true;
  REQUIRE(validate(aware).ok());
  ScriptedGaitConfig flat = aware;
  flat.reactive_aware = false;
  auto climb = [](const ScriptedGaitConfig& c, std::uint64_t seed, double seconds) {
    Rng trng(seed);
    KinematicHarness h = standing_harness(std::make_shared<Heightfield>(make_runway(TerrainType::StairsUp, 0.5, trng).field));
    const double z0 = h.base_pose().position.z();
    ReactiveGait g(c);
    g.reset(h);
    const ReactiveWalk w = walk_reactive(h, g, seconds);
    return std::make_pair(w, h.base_pose().position.z() - z0);
  };
  int climbed = 0;
  double rise_flat = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const auto [wa, rise] = climb(aware, seed, 10.0);
    const auto [wf, rf] = climb(flat, seed, 10.0);
    MESSAGE("stairs runway " << seed << ": with reactive_aware " << wa.distance << " m, rising " << rise << " m, "
                             << wa.touchdowns << " touchdowns; without " << wf.distance << " m, rising " << rf << " m");
    climbed += rise > 0.55 ? 1 : 0;  // (four risers)
    rise_flat = std::max(rise_flat, rf);
  }
  CHECK(climbed >= 4);
  CHECK(rise_flat < 0.25);

  // the pieces it reads are the ground and the feet: two gaits with different pasts give the
  // same command at the same state on the stairs, bit for bit
  Rng trng(1);
  KinematicHarness h = standing_harness(std::make_shared<Heightfield>(make_runway(TerrainType::StairsUp, 0.5, trng).field));
  ReactiveGait walked(aware), fresh(aware);
  walked.reset(h);
  fresh.reset(h);
  const ReactiveGait fresh_at_start = fresh;
  const std::pair<int, int> n = same_commands(h, walked, fresh_at_start, 1200, 40);
  const int compared = n.first, equal = n.second;
  CHECK(compared == 30);
  CHECK(equal == compared);
  CHECK(h.base_pose().position.z() > 0.9);  // (it climbed while compared: 6 s, the pelvis from about 0.75 m)

  // by name: 0 or 1 only
  ScriptedGaitConfig c;
  CHECK(set_gait_parameter(c, "reactive_aware", 1).ok());
  CHECK(c.reactive_aware);
  CHECK(set_gait_parameter(c, "reactive_aware", 0).ok());
  CHECK_FALSE(c.reactive_aware);
  CHECK_FALSE(set_gait_parameter(c, "reactive_aware", 0.5).ok());
  c.reactive_aware = true;
  c.max_step = 0.6;  // (its foothold search's range is checked as the scripted aware gait's)
  CHECK_FALSE(validate(c).ok());
}

TEST_CASE("with step_extension the reactive gait steps onto a tread rather than across its riser") {
  // a stairs-up runway at difficulty 0.3 (risers of about 0.10 m, treads of 0.30 m), the
  // benchmark's gait, the robot standing with its feet `before` m short of the first riser's
  // edge. From 0.26 m no level foothold lies within max_step (0.32 m) of the stance foot: the
  // tread is a little too far, the floor before the riser too near; the most level foothold in
  // range straddles the riser, the toes on the tread's edge, and from there the next step up
  // tips the robot back. A few centimetres more reach put the foot on the tread.
  Rng trng(1);
  const auto field = std::make_shared<Heightfield>(make_runway(TerrainType::StairsUp, 0.3, trng).field);
  KinematicHarness probe;
  REQUIRE(probe.set_terrain(field).ok());
  const double y = 1.5;
  double edge = 0;  // where the ground first rises past half a riser (the riser is about 0.10 m)
  for (double x = 1.0; x < 4.0 && edge == 0; x += 0.005)
    if (probe.terrain_height(x, y) > probe.terrain_height(1.0, y) + 0.05) edge = x;
  REQUIRE(edge > 1.5);
  struct Start {
    double first_x = 0, heel = 0, toe = 0, rise = 0;
  };
  auto start = [&](double extension, double before) {
    ScriptedGaitConfig c;
    c.speed = 0.7;
    c.swing_speed = 3.0;
    c.reactive_aware = true;
    c.step_extension = extension;
    REQUIRE(validate(c).ok());
    KinematicHarness h;
    REQUIRE(h.set_terrain(field).ok());
    ResetSpec rs;
    rs.x = 1.0;
    rs.y = y;
    h.reset(rs);
    rs.x += edge - before - h.foot(0).position.x();  // (the feet side by side, `before` short of the edge)
    h.reset(rs);
    const double z0 = h.base_pose().position.z();
    ReactiveGait g(c);
    g.reset(h);
    std::array<bool, 2> was{{true, true}};
    Start out;
    bool first = true;
    walk_reactive(h, g, 8.0, [&](const KinematicHarness& s) {
      for (int k = 0; k < 2; ++k) {
        const FootContact f = s.foot(k);
        if (f.contact && !was[static_cast<std::size_t>(k)] && first) {
          first = false;
          // the ground under the sole's heel and under its toes (the sole reaches 0.05 m behind
          // the foot frame and 0.12 m ahead of it)
          out.first_x = f.position.x();
          out.heel = s.terrain_height(f.position.x() - 0.04, f.position.y());
          out.toe = s.terrain_height(f.position.x() + 0.11, f.position.y());
        }
        was[static_cast<std::size_t>(k)] = f.contact;
      }
    });
    out.rise = h.base_pose().position.z() - z0;
    return out;
  };
  const double floor = probe.terrain_height(1.0, y), tread = probe.terrain_height(edge + 0.15, y);
  const Start a = start(0.0, 0.26), b = start(0.06, 0.26);
  MESSAGE("riser edge at x " << edge << " (floor " << floor << ", tread " << tread << "), feet 0.26 m before it: without "
                             << "step_extension the first footfall at x " << a.first_x << " (ground under heel " << a.heel
                             << ", toes " << a.toe << "), rising " << a.rise << " m in 8 s; with 0.06 at x " << b.first_x
                             << " (" << b.heel << ", " << b.toe << "), rising " << b.rise << " m");
  CHECK(a.heel < floor + 0.02);  // across the riser
  CHECK(a.toe > tread - 0.02);
  CHECK(b.heel > tread - 0.02);  // on the tread
  CHECK(b.toe > tread - 0.02);
  CHECK(b.first_x - (edge - 0.26) <= 0.32 + 0.06 + 0.05);
  CHECK(b.rise > 0.35);  // (up four risers or more)
  // where a level foothold lies in range, step_extension changes nothing
  const Start c = start(0.0, 0.40), d = start(0.06, 0.40);
  CHECK(c.first_x == d.first_x);
  CHECK(c.rise == d.rise);

  ScriptedGaitConfig bad;
  bad.step_extension = -0.01;
  CHECK_FALSE(validate(bad).ok());
  bad.step_extension = 0.2;
  CHECK_FALSE(validate(bad).ok());
  CHECK(set_gait_parameter(bad, "step_extension", 0.06).ok());
  CHECK(bad.step_extension == 0.06);
  CHECK(validate(bad).ok());
}
