// SPDX-License-Identifier: BSD-3-Clause
// The scripted gait on the kinematic harness: it walks flat ground for a whole episode (the
// harness can be walked, with the stance foot pinned and the zero-moment point inside the
// support), the same start gives the same walk, it runs through the task's physics-rate hook,
// and as the flat-ground gait it fails the runways it cannot see: stairs up, gap and hurdle.

#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "../support/quiet_task.hpp"

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

using namespace cmoe;

namespace {

struct Walk {
  double distance = 0;   // forward, pelvis (m)
  double max_tilt = 0;   // |projected gravity xy| at most
  double max_slip = 0;   // the harness's largest pinned-foot move in one step (m)
  double max_stance_jump = 0;  // the stance foot's largest move in one step of single support (m)
  Index illegal = 0, steps = 0;
  Eigen::Vector3d end = Eigen::Vector3d::Zero();
};

// `seconds` of the gait on a harness (flat plane unless given a terrain)
Walk walk(double seconds, ScriptedGaitConfig gc = {}, std::shared_ptr<const Heightfield> terrain = nullptr,
          std::vector<Eigen::Vector3d>* landings = nullptr) {
  KinematicHarness h;
  if (terrain) REQUIRE(h.set_terrain(terrain).ok());
  ResetSpec rs;
  rs.x = 1.0;
  rs.y = 1.5;
  h.reset(rs);
  REQUIRE(validate(gc).ok());
  ScriptedGait g(gc);
  g.reset(h);
  JointCommand cmd = JointCommand::zeros(12);
  Walk w;
  const double x0 = h.base_pose().position.x();
  const Index n = static_cast<Index>(std::lround(seconds / h.physics_dt()));
  for (Index i = 0; i < n; ++i) {
    const int stance = h.stance_foot();
    const bool single = !h.double_support();
    const Eigen::Vector3d before = h.foot(stance).position;
    g.command(h, cmd);
    h.set_joint_command(cmd);
    const Index touchdowns = h.events().touchdowns;
    h.step();
    if (landings && h.events().touchdowns > touchdowns)
      for (int k = 0; k < 2; ++k)
        if (h.foot(k).contact && k != stance) landings->push_back(h.foot(k).position);
    if (single && h.stance_foot() == stance && !h.double_support())
      w.max_stance_jump = std::max(w.max_stance_jump, (h.foot(stance).position - before).norm());
    const Eigen::Vector3d gr = projected_gravity_wxyz(h.base_pose().quat_wxyz);
    w.max_tilt = std::max(w.max_tilt, gr.head<2>().norm());
    w.illegal = std::max(w.illegal, h.illegal_contacts());
    if (w.illegal > 0 || w.max_tilt > 0.84) break;
  }
  w.end = h.base_pose().position;
  w.distance = w.end.x() - x0;
  w.max_slip = h.events().max_slip;
  w.steps = g.steps();
  return w;
}

}  // namespace

TEST_CASE("the scripted gait walks flat ground for a whole episode") {
  const Walk w = walk(20.0);
  INFO("distance " << w.distance << " m, tilt " << w.max_tilt << ", slip " << w.max_slip << ", steps " << w.steps);
  CHECK(w.illegal == 0);
  CHECK(w.max_tilt < 0.1);  // upright throughout: the zero-moment point stayed in the support
  // the benchmark's success: at least half of 0.8 m/s x 20 s
  CHECK(w.distance >= 8.0);
  CHECK(w.distance <= 0.5 * 20.0 + 0.5);  // at the gait's speed, not faster
  CHECK(w.steps >= 25);
  CHECK(w.max_stance_jump < 1e-6);  // the stance foot never moves
  CHECK(w.max_slip < 0.01);         // the closed chain in double support barely slides
  CHECK(std::abs(w.end.y() - 1.5) < 0.15);  // along its heading
}

TEST_CASE("the same start gives the same walk, a different speed another") {
  const Walk a = walk(5.0), b = walk(5.0);
  CHECK(a.end.x() == b.end.x());
  CHECK(a.end.y() == b.end.y());
  CHECK(a.end.z() == b.end.z());
  ScriptedGaitConfig slow;
  slow.speed = 0.3;
  const Walk c = walk(5.0, slow);
  CHECK(c.illegal == 0);
  CHECK(c.distance < a.distance - 0.2);
}

TEST_CASE("scripted gait configs out of range are refused") {
  ScriptedGaitConfig c;
  CHECK(validate(c).ok());
  c.speed = 0;
  CHECK_FALSE(validate(c).ok());
  c = {};
  c.tracking_bandwidth = std::nan("");
  CHECK_FALSE(validate(c).ok());
  c = {};
  c.window_back = 0.2;
  CHECK_FALSE(validate(c).ok());
  c = {};
  c.inset = 0.5;
  CHECK_FALSE(validate(c).ok());
}

TEST_CASE("gait parameters by name: set, unknown names and bad values refused") {
  ScriptedGaitConfig c = terrain_aware_gait();
  REQUIRE(set_gait_parameter(c, "clearance", 0.09).ok());
  CHECK(c.clearance == 0.09);
  REQUIRE(set_gait_parameter(c, "lift_wait", 0.2).ok());
  CHECK(c.lift_wait == 0.2);
  REQUIRE(set_gait_parameter(c, "max_step", 0.3).ok());
  CHECK(c.max_step == 0.3);
  CHECK(c.terrain_aware);  // not a parameter: untouched
  CHECK(validate(c).ok());
  const Status unknown = set_gait_parameter(c, "clearence", 0.09);
  CHECK_FALSE(unknown.ok());
  CHECK(unknown.message().find("clearence") != std::string::npos);
  CHECK(unknown.message().find("clearance") != std::string::npos);  // the known names listed
  CHECK(unknown.message().find("lift_wait") != std::string::npos);
  REQUIRE(set_gait_parameter(c, "min_step", 0.25).ok());  // stored; validate() refuses it (> step_length)
  CHECK_FALSE(validate(c).ok());
  c = terrain_aware_gait();
  REQUIRE(set_gait_parameter(c, "swing_speed", std::nan("")).ok());
  CHECK(validate(c).message().find("swing_speed") != std::string::npos);
}

TEST_CASE("the task's physics-rate hook: a hook that keeps the command is step(), the gait walks through it") {
  const TaskConfig tc = test::quiet_task_config();
  EpisodeSpec sp;
  sp.x = 1.0;
  sp.y = 1.5;
  Vector<double> a = Vector<double>::Constant(12, 0.3);
  // a hook that leaves the command alone: bit for bit the plain step
  KinematicHarness h1, h2;
  LocomotionTask<KinematicHarness> t1(tc, g1_description()), t2(tc, g1_description());
  REQUIRE(t1.bind(h1).ok());
  REQUIRE(t2.bind(h2).ok());
  Rng r1(3), r2(3);
  t1.reset(h1, sp, r1);
  t2.reset(h2, sp, r2);
  for (int i = 0; i < 20; ++i) {
    const StepOutcome o1 = t1.step(h1, a, r1);
    const StepOutcome o2 = t2.step_with_commands(h2, a, [](const KinematicHarness&, JointCommand&) {}, r2);
    CHECK(o1.reward == o2.reward);
  }
  CHECK(h1.base_pose().position == h2.base_pose().position);
  // the gait through the hook, for 10 s: the task's terminations never fire and it gets on
  KinematicHarness h3;
  LocomotionTask<KinematicHarness> t3(tc, g1_description());
  REQUIRE(t3.bind(h3).ok());
  Rng r3(5);
  t3.reset(h3, sp, r3);
  ScriptedGait g;
  g.reset(h3);
  a.setZero();
  bool ended = false;
  for (int i = 0; i < 500 && !ended; ++i) {
    const StepOutcome o = t3.step_with_commands(h3, a, [&g](const KinematicHarness& h, JointCommand& c) { g.command(h, c); }, r3);
    ended = o.terminated || o.truncated;
  }
  CHECK_FALSE(ended);
  CHECK(t3.progress() > 3.5);
}

TEST_CASE("the flat-ground gait fails stairs up, gap and hurdle at mid difficulty") {
  BenchmarkConfig c;
  c.terrains = {TerrainType::StairsUp, TerrainType::Gap, TerrainType::Hurdle};
  c.robots = 4;
  c.runway_variants = 2;
  c.observation_noise = false;
  c.height_noise = false;
  auto rep = run_benchmark_scripted(c, ScriptedGaitConfig{});
  REQUIRE(rep.ok());
  for (const TerrainResult& t : rep.value().terrains) {
    INFO(std::string(to_string(t.terrain)) << ": distance " << t.mean_distance);
    CHECK(t.successes == 0);
    CHECK(t.mean_distance < 4.0);
    CHECK(t.ends[static_cast<std::size_t>(EpisodeEnd::TimeOut)] == 0);  // every run ended by a fall
  }
}

TEST_CASE("the flat-ground gait falls at a gap's edge, the task ending the episode there") {
  // a smooth runway (no roughness: the walk is not chaotic) whose first gap is 0.45 m wide
  Rng rng(11);
  TerrainTileConfig tile;
  tile.length = 18.0;
  tile.width = 3.0;
  tile.roughness = false;
  const Terrain gap = generate_terrain(TerrainType::Gap, 0.5, tile, rng);
  REQUIRE(!gap.features.feature_x.empty());
  KinematicHarness h;
  REQUIRE(h.set_terrain(std::make_shared<Heightfield>(gap.field)).ok());
  const TaskConfig tc = test::quiet_task_config();
  LocomotionTask<KinematicHarness> task(tc, g1_description());
  REQUIRE(task.bind(h).ok());
  EpisodeSpec sp;
  sp.x = 1.0;
  sp.y = 1.5;
  sp.terrain = TerrainType::Gap;
  sp.difficulty = 0.5;
  Rng r(5);
  task.reset(h, sp, r);
  ScriptedGait g;
  g.reset(h);
  const Vector<double> a = Vector<double>::Zero(12);
  StepOutcome o;
  for (int i = 0; i < 1000 && !o.terminated && !o.truncated; ++i)
    o = task.step_with_commands(h, a, [&g](const KinematicHarness& hh, JointCommand& c) { g.command(hh, c); }, r);
  const double edge = gap.features.feature_x[0];
  const double low_foot = std::min(h.foot(0).position.z(), h.foot(1).position.z());
  INFO("ended " << std::string(to_string(o.end)) << " at x " << h.base_pose().position.x() << ", first gap at " << edge
                << ", lowest foot at z " << low_foot);
  CHECK(o.terminated);  // a fall (forward into the gap: tilt or below the gap-fall height)
  CHECK((o.end == EpisodeEnd::Tilt || o.end == EpisodeEnd::FellIntoGap));
  CHECK(h.base_pose().position.x() > edge - 0.5);  // at its edge (it walks a plane: see above)
  CHECK(h.base_pose().position.x() < edge + 0.5);
}

TEST_CASE("the terrain-aware gait walks rough flat, sloped and stairs-up runways at mid difficulty") {
  BenchmarkConfig c;
  c.terrains = {TerrainType::Flat, TerrainType::Slope, TerrainType::StairsUp};
  c.robots = 4;
  c.runway_variants = 4;
  c.observation_noise = false;
  c.height_noise = false;
  REQUIRE(c.difficulty == 0.5);
  const ScriptedGaitConfig aware = terrain_aware_gait();
  REQUIRE(validate(aware).ok());
  auto rep = run_benchmark_scripted(c, aware);
  REQUIRE(rep.ok());
  for (const TerrainResult& t : rep.value().terrains) {
    INFO(std::string(to_string(t.terrain)) << ": " << t.successes << " of 4, distance " << t.mean_distance);
    CHECK(t.successes >= 3);  // (the walk on rough ground is chaotic: not an exact count)
    CHECK(t.mean_distance > 7.0);
    CHECK(t.ends[static_cast<std::size_t>(EpisodeEnd::TimeOut)] >= 3);  // walked the 20 s
    // it gets there by steps of at most max_step (0.32 m), its feet sliding little
    INFO(t.mean_footfalls << " footfalls, " << t.mean_slid << " m slid per robot");
    CHECK(t.mean_footfalls * 0.32 > t.mean_distance);
    CHECK(t.mean_slid < 0.1 * t.mean_distance);
  }
}

TEST_CASE("the terrain-aware gait puts its feet on the stairs' treads, not across their edges") {
  Rng rng(3);
  const Terrain stairs = make_runway(TerrainType::StairsUp, 0.5, rng);
  for (bool aware : {false, true}) {
    KinematicHarness h;
    REQUIRE(h.set_terrain(std::make_shared<Heightfield>(stairs.field)).ok());
    ResetSpec rs;
    rs.x = 1.0;
    rs.y = 1.5;
    h.reset(rs);
    ScriptedGait g(aware ? terrain_aware_gait() : ScriptedGaitConfig{});
    g.reset(h);
    JointCommand cmd = JointCommand::zeros(12);
    Index on_treads = 0, landings = 0, partial = 0;
    for (int i = 0; i < 1600 && h.illegal_contacts() == 0; ++i) {
      g.command(h, cmd);
      h.set_joint_command(cmd);
      h.step();
      if (h.events().touchdowns != landings) {
        landings = h.events().touchdowns;
        if (h.events().partial_footholds + h.events().lost_footholds == partial)
          for (int k = 0; k < 2; ++k) on_treads += h.foot(k).contact && h.foot(k).position.z() > 0.1 ? 1 : 0;
        partial = h.events().partial_footholds + h.events().lost_footholds;
      }
    }
    INFO(std::string(aware ? "aware" : "flat-ground") << " gait: " << landings << " landings, " << partial << " across an edge");
    if (aware) {
      CHECK(partial == 0);    // every landing on level ground
      CHECK(on_treads >= 1);  // up onto the stairs
    } else {
      CHECK(partial >= 1);    // nominal steps land across the stairs' edges
    }
  }
}

TEST_CASE("a foot put down over an edge is a partial foothold, supported on the sole that rests") {
  // where the gait puts its feet down on flat ground
  std::vector<Eigen::Vector3d> landings;
  (void)walk(4.0, {}, nullptr, &landings);
  REQUIRE(landings.size() >= 4);
  const Eigen::Vector3d at = landings[3];
  // the same walk with the ground 6 cm lower from 5 cm ahead of that foot frame: its heel rests,
  // its toe (0.12 m ahead of the frame) is over the drop
  const double hs = 0.02, edge = at.x() + 0.05;
  auto field = std::make_shared<Heightfield>(make_heightfield(static_cast<Index>(6.0 / hs), static_cast<Index>(3.0 / hs), hs));
  for (Index i = 0; i < field->nx(); ++i)
    if (static_cast<double>(i) * hs > edge + hs) field->heights.row(i).setConstant(-0.06f);
  KinematicHarness h;
  REQUIRE(h.set_terrain(field).ok());
  ResetSpec rs;
  rs.x = 1.0;
  rs.y = 1.5;
  h.reset(rs);
  ScriptedGait g;
  g.reset(h);
  JointCommand cmd = JointCommand::zeros(12);
  Index landed = 0;
  bool checked = false;
  for (int i = 0; i < 800 && !checked; ++i) {
    const Index before = h.events().touchdowns;
    g.command(h, cmd);
    h.set_joint_command(cmd);
    h.step();
    if (h.events().touchdowns == before) continue;
    if (++landed < 4) continue;
    // the fourth landing: on the edge
    CHECK(h.events().partial_footholds == 1);
    CHECK(h.events().lost_footholds == 0);
    std::array<Eigen::Vector2d, 8> poly;
    const int n = h.support_polygon(poly);
    REQUIRE(n >= 3);
    double front = -1e9;
    for (int k = 0; k < n; ++k) front = std::max(front, poly[static_cast<std::size_t>(k)].x());
    // the support reaches the resting heel points (and the margin), not the toe over the drop
    CHECK(front < edge + h.config().support_margin_x + 0.02);
    CHECK(front < at.x() + 0.12);
    checked = true;
  }
  CHECK(checked);
}
