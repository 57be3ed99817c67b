// SPDX-License-Identifier: BSD-3-Clause
// The MuJoCo adapter (built when CMake finds MuJoCo): the behaviour checks every adapter runs,
// on a plane and on curriculum terrain; the model's kinematics against the harness's leg
// kinematics; its heightfield against the cmoe heightfield at the cell corners (MuJoCo's rays);
// the standing weight on the feet; illegal contacts; the payload; the observation parity with
// the harness (the same robot state gives the same 527 + 128 observations).

#include "cmoe/sim/adapter_checks.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/mujoco_adapter.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "cmoe/terrain/generators.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
CMOE_EIGEN_INCLUDE_END

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>

using namespace cmoe;

namespace {
std::shared_ptr<const Heightfield> runway(TerrainType t, double difficulty, std::uint64_t seed) {
  Rng rng(seed);
  return std::make_shared<const Heightfield>(make_runway(t, difficulty, rng).field);
}

MujocoAdapter make(std::shared_ptr<const Heightfield> terrain, const MujocoAdapterConfig& c = {}) {
  Result<MujocoAdapter> a = MujocoAdapter::create(std::move(terrain), c);
  REQUIRE_MESSAGE(a, (a ? std::string() : a.error().message()));
  return std::move(a).value();
}

JointCommand hold_default(const RobotDescription& r) {
  JointCommand c = JointCommand::zeros(12);
  for (Index i = 0; i < 12; ++i) {
    const JointSpec& j = r.joints[static_cast<std::size_t>(i)];
    c.q(i) = j.default_position;
    c.kp(i) = j.kp;
    c.kd(i) = j.kd;
  }
  return c;
}

Eigen::Vector3d body_pos(const MujocoAdapter& a, const char* name) {
  const int b = mj_name2id(a.model(), mjOBJ_BODY, name);
  REQUIRE(b >= 0);
  return Eigen::Vector3d(a.data()->xpos[3 * b], a.data()->xpos[3 * b + 1], a.data()->xpos[3 * b + 2]);
}
}  // namespace

static_assert(check_simulator_adapter<MujocoAdapter>(), "the MuJoCo adapter implements the contract");
static_assert(has_heightfield_terrain_v<MujocoAdapter>, "and exposes its heightfield");

TEST_CASE("MuJoCo adapter: the behaviour checks pass on a plane and on curriculum runways") {
  MujocoAdapter plane = make(nullptr);
  const Status s0 = check_adapter(plane, g1_description());
  CHECK_MESSAGE(s0, (s0 ? std::string() : s0.message()));
  for (TerrainType t : {TerrainType::Flat, TerrainType::Slope, TerrainType::StairsUp}) {
    MujocoAdapter a = make(runway(t, 0.4, 3));
    AdapterCheckOptions o;
    o.x = 1.0;  // on the start platform
    o.y = 1.5;
    const Status s = check_adapter(a, g1_description(), o);
    INFO(to_string(t));
    CHECK_MESSAGE(s, (s ? std::string() : s.message()));
  }
}

TEST_CASE("MuJoCo adapter: the model's kinematics equal the harness's leg kinematics") {
  MujocoAdapter a = make(nullptr);
  const LegGeometry g = a.config().leg;
  Rng rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    ResetSpec rs;
    rs.q = Vector<double>(12);
    for (Index i = 0; i < 12; ++i) {
      const JointSpec& j = a.config().robot.joints[static_cast<std::size_t>(i)];
      rs.q(i) = rng.uniform(std::max(j.lower, -1.2), std::min(j.upper, 1.2));
    }
    a.reset(rs);  // (the joints within their limits: all of these are)
    const BasePose p = a.base_pose();
    const Eigen::Matrix3d R = rotation_wxyz(p.quat_wxyz);
    for (int side = 0; side < 2; ++side) {
      LegFrames f;
      leg_forward_kinematics(g, side == 0 ? +1 : -1, rs.q.data() + 6 * side, f);
      const std::string s = side == 0 ? "left" : "right";
      const auto in_base = [&](const char* body) { return Eigen::Vector3d(R.transpose() * (body_pos(a, (s + body).c_str()) - p.position)); };
      CHECK((in_base("_knee_link") - f.knee).norm() < 1e-9);
      CHECK((in_base("_ankle_pitch_link") - f.ankle).norm() < 1e-9);
      CHECK((in_base("_ankle_roll_link") - f.foot).norm() < 1e-9);
      const FootContact fc = a.foot(side);
      CHECK((R.transpose() * rotation_wxyz(fc.quat_wxyz) - f.foot_rotation).norm() < 1e-9);
      for (std::size_t k = 0; k < 4; ++k) CHECK((R.transpose() * (fc.sole_points[k] - p.position) - f.sole[k]).norm() < 1e-9);
    }
  }
}

TEST_CASE("MuJoCo adapter: its heightfield is the cmoe heightfield at the cell corners") {
  const auto hf = runway(TerrainType::StairsUp, 0.6, 7);
  MujocoAdapter a = make(hf);
  Rng rng(9);
  int checked = 0;
  for (int k = 0; k < 200; ++k) {
    const Index i = 1 + static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(hf->nx() - 2)));
    const Index j = 1 + static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(hf->ny() - 2)));
    const mjtNum from[3] = {hf->world_x(i), hf->world_y(j), 10.0}, down[3] = {0, 0, -1};
    int geom = -1;
    const mjtNum d = mj_ray(a.model(), a.data(), from, down, nullptr, 1, -1, &geom);
    if (d < 0) continue;
    ++checked;
    const double want = static_cast<double>(hf->heights(i, j));
    CHECK(std::abs((10.0 - d) - want) < 2e-4);  // MuJoCo keeps the data as floats in [0, 1]
    CHECK(std::abs(a.terrain_height(hf->world_x(i), hf->world_y(j)) - want) < 1e-6);
  }
  CHECK(checked > 150);
}

TEST_CASE("MuJoCo adapter: standing puts the robot's weight on its feet at the default pose's height") {
  MujocoAdapter a = make(nullptr);
  const RobotDescription r = g1_description();
  CHECK(std::abs(a.mass() - r.mass) < 1e-9);
  CHECK(std::abs(a.base_pose().position.z() - 0.784) < 0.01);  // the G1's 0.784 m
  a.set_joint_command(hold_default(r));
  double worst = 0;
  for (int s = 0; s < 60; ++s) {  // 0.3 s: before the unbalanced pose tips over
    a.step();
    if (s < 20) continue;
    const double fz = a.foot(0).contact_force.z() + a.foot(1).contact_force.z();
    worst = std::max(worst, std::abs(fz / (a.mass() * 9.81) - 1.0));
    CHECK(a.foot(0).contact);
    CHECK(a.foot(1).contact);
    CHECK(a.illegal_contacts() == 0);
  }
  CHECK(worst < 0.05);
  // the left and right feet carry the same share on a symmetric stance
  CHECK(std::abs(a.foot(0).contact_force.z() - a.foot(1).contact_force.z()) < 1.0);
  // a payload is carried too
  a.set_payload(10.0);
  a.reset(ResetSpec{});
  a.set_joint_command(hold_default(r));
  for (int s = 0; s < 40; ++s) a.step();
  CHECK(std::abs(a.mass() - (r.mass + 10.0)) < 1e-9);
  CHECK(std::abs((a.foot(0).contact_force.z() + a.foot(1).contact_force.z()) / (a.mass() * 9.81) - 1.0) < 0.05);
}

TEST_CASE("MuJoCo adapter: a robot that falls has illegal contacts, and bad inputs leave it finite") {
  MujocoAdapter a = make(nullptr);
  const RobotDescription r = g1_description();
  JointCommand limp = JointCommand::zeros(12);  // no torque: it collapses
  a.set_joint_command(limp);
  Index most = 0;
  for (int s = 0; s < 400; ++s) {
    a.step();
    most = std::max(most, a.illegal_contacts());
  }
  CHECK(most >= 1);
  CHECK(a.base_pose().position.z() < 0.4);
  // NaN and wrong-size commands, a NaN force: ignored
  a.reset(ResetSpec{});
  a.set_joint_command(hold_default(r));
  JointCommand nan = hold_default(r);
  nan.kp(3) = std::nan("");
  a.set_joint_command(nan);
  a.set_joint_command(JointCommand::zeros(11));
  a.apply_base_force(Eigen::Vector3d(std::nan(""), 0, 0));
  ResetSpec bad;
  bad.x = std::nan("");
  bad.q = Vector<double>::Constant(12, std::nan(""));
  a.reset(bad);
  for (int s = 0; s < 20; ++s) a.step();
  CHECK(a.base_pose().position.allFinite());
  CHECK(std::abs(a.base_pose().position.z() - 0.784) < 0.02);  // still standing: the commands were ignored
  CHECK(a.divergences() == 0);
}

TEST_CASE("MuJoCo adapter: a push moves the base, and the bad configs are refused with the field named") {
  MujocoAdapter a = make(nullptr);
  a.set_joint_command(hold_default(g1_description()));
  a.apply_base_force(Eigen::Vector3d(0, 2000, 0));  // one physics step of 2 kN sideways
  a.step();
  for (int s = 0; s < 5; ++s) a.step();
  CHECK(a.base_twist().linear.y() > 0.1);
  MujocoAdapterConfig c;
  c.substeps = 0;
  CHECK_FALSE(MujocoAdapter::create(nullptr, c));
  c = MujocoAdapterConfig{};
  c.model.timestep = -1;
  Result<MujocoAdapter> e = MujocoAdapter::create(nullptr, c);
  REQUIRE_FALSE(e);
  CHECK(e.error().message().find("timestep") != std::string::npos);
  c = MujocoAdapterConfig{};
  c.robot.joints.pop_back();
  CHECK_FALSE(MujocoAdapter::create(nullptr, c));
}

TEST_CASE("MuJoCo adapter: the same robot state gives the harness's observations") {
  // both adapters on the same runway, reset to the same joints and place; the task's
  // observations at the reset (history, heights, critic) and after one zero-velocity read
  const auto hf = runway(TerrainType::Flat, 0.0, 2);  // level ground: both place the base alike
  MujocoAdapter mj = make(hf);
  KinematicHarness kh;
  REQUIRE(kh.set_terrain(hf));
  TaskConfig tc;
  tc.randomization.enabled = false;
  LocomotionTask<MujocoAdapter> tm(tc, g1_description());
  LocomotionTask<KinematicHarness> th(tc, g1_description());
  REQUIRE(tm.bind(mj));
  REQUIRE(th.bind(kh));
  EpisodeSpec sp;
  sp.x = 2.0;
  sp.y = 1.5;
  sp.yaw = 0.3;
  sp.terrain = TerrainType::Flat;
  Rng r1(17), r2(17);
  tm.reset(mj, sp, r1);
  th.reset(kh, sp, r2);
  CHECK((mj.base_pose().position - kh.base_pose().position).norm() < 1e-6);
  const ObservationLayout& L = tm.layout();
  Vector<float> am(L.actor_size), ah(L.actor_size), cm(L.critic_size), ch(L.critic_size);
  tm.actor_observation(am);
  th.actor_observation(ah);
  tm.critic_observation(cm);
  th.critic_observation(ch);
  CHECK(L.actor_size == 527);
  CHECK(L.critic_size == 128);
  CHECK((am - ah).cwiseAbs().maxCoeff() < 1e-5f);
  CHECK((cm - ch).cwiseAbs().maxCoeff() < 1e-5f);
  CHECK(am.cwiseAbs().maxCoeff() > 0.0f);
}

TEST_CASE("MuJoCo adapter: a vectorised environment on one shared model steps, resets and stays finite") {
  SimVecEnvConfig c;
  c.n_envs = 4;
  c.curriculum.n_levels = 2;
  c.curriculum.max_init_level = 1;
  c.tile.length = 4;
  c.tile.width = 4;
  c.tile.start_platform = 1.0;
  c.spawn_noise = 0.4;
  c.task.episode_seconds = 0.4;  // 20 steps: auto-resets within the run
  auto env = make_mujoco_vec_env<float>(c);
  REQUIRE(env);
  SimVecEnv<float, MujocoAdapter>& e = *env.value();
  CHECK(&e.adapter(0).shared_model() == &e.adapter(3).shared_model());
  CHECK(e.spec().n_actor_obs == 527);
  CHECK(e.spec().n_critic_obs == 128);
  Rng rng(1);
  EnvBuffers<float> b;
  e.reset(rng, b);
  Matrix<float> a = Matrix<float>::Zero(12, 4);
  Index ends = 0;
  for (int s = 0; s < 50; ++s) {
    e.step(a, rng, b);
    CHECK(b.actor_obs.allFinite());
    CHECK(b.critic_obs.allFinite());
    CHECK(b.reward.allFinite());
    for (Index k = 0; k < 4; ++k) ends += b.terminated[static_cast<std::size_t>(k)] || b.truncated[static_cast<std::size_t>(k)];
  }
  CHECK(ends >= 4);
  // bad configs come back as errors
  SimVecEnvConfig bad = c;
  bad.n_envs = 0;
  CHECK_FALSE(make_mujoco_vec_env<float>(bad));
  MujocoAdapterConfig mbad;
  mbad.model.friction = -1;
  CHECK_FALSE(make_mujoco_vec_env<float>(c, mbad));
  SimVecEnvConfig taught = c;  // the gait expert needs a copyable simulator
  taught.expert = true;
  auto refused = make_mujoco_vec_env<float>(taught);
  REQUIRE_FALSE(refused);
  CHECK(refused.error().message().find("expert") != std::string::npos);
}

TEST_CASE("MuJoCo adapter: the benchmark runs in MuJoCo robot by robot against the harness's") {
  BenchmarkConfig c;
  c.terrains = {TerrainType::Flat, TerrainType::StairsUp};
  c.robots = 4;
  c.runway_variants = 2;
  c.seconds = 3.0;
  c.threads = 2;
  const auto zero = [](Index) { return zero_controller(); };
  Result<BenchmarkReport> h = run_benchmark(c, zero);
  Result<BenchmarkReport> m = run_benchmark_mujoco(c, zero);
  REQUIRE(h);
  REQUIRE(m);
  for (const TerrainResult& t : m.value().terrains) {
    REQUIRE(t.episodes.size() == 4);
    // holding the default pose with the PD alone: every MuJoCo robot falls within 3 s
    for (const EpisodeRecord& e : t.episodes) {
      CHECK_FALSE(e.success);
      CHECK((e.end == EpisodeEnd::Tilt || e.end == EpisodeEnd::IllegalContact));  // a fall
      CHECK(e.seconds < 3.0);
    }
  }
  Result<std::vector<BenchmarkAgreement>> g = compare_benchmarks(h.value(), m.value());
  REQUIRE(g);
  REQUIRE(g.value().size() == 2);
  for (const BenchmarkAgreement& a : g.value()) {
    CHECK(a.robots == 4);
    CHECK(a.same_outcome == 4);  // nobody succeeds standing still
    CHECK(a.mean_abs_progress_difference >= 0.0);
  }
  // the same seed gives the same MuJoCo episodes, whatever the thread count
  c.threads = 1;
  Result<BenchmarkReport> m1 = run_benchmark_mujoco(c, zero);
  REQUIRE(m1);
  for (std::size_t t = 0; t < 2; ++t)
    for (std::size_t r = 0; r < 4; ++r)
      CHECK(m1.value().terrains[t].episodes[r].progress == m.value().terrains[t].episodes[r].progress);
  // the scripted gait in both: it walks the harness's flat runway; MuJoCo's robots fall (the
  // gait has no balance feedback, docs/results.md), episodes recorded all the same
  c.terrains = {TerrainType::Flat};
  c.threads = 2;
  Result<BenchmarkReport> hs = run_benchmark_scripted(c, ScriptedGaitConfig{});
  Result<BenchmarkReport> ms = run_benchmark_mujoco_scripted(c, ScriptedGaitConfig{});
  REQUIRE(hs);
  REQUIRE(ms);
  int walked = 0;  // (the flat runway's rough ground stops 2 % of the harness's walks)
  for (const EpisodeRecord& e : hs.value().terrains[0].episodes) walked += e.end == EpisodeEnd::TimeOut && e.progress > 0.6 ? 1 : 0;
  CHECK(walked >= 3);
  REQUIRE(ms.value().terrains[0].episodes.size() == 4);
  for (const EpisodeRecord& e : ms.value().terrains[0].episodes) CHECK(std::isfinite(e.progress));
  Result<std::vector<BenchmarkAgreement>> gs = compare_benchmarks(hs.value(), ms.value());
  REQUIRE(gs);
  CHECK(gs.value()[0].robots == 4);
  CHECK_FALSE(run_benchmark_mujoco_scripted(c, [] {
                ScriptedGaitConfig b;
                b.speed = -1;
                return b;
              }()));
}

namespace {
// the robot's potential energy (J) at MuJoCo data `d` after mj_kinematics
double potential_energy(const mjModel* m, const mjData* d) {
  double u = 0;
  for (int b = 1; b < m->nbody; ++b) u -= m->body_mass[b] * m->opt.gravity[2] * d->xipos[3 * b + 2];
  return u;
}
Eigen::Isometry3d body_transform(const mjData* d, int b) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = d->xmat[9 * b + 3 * r + c];
    T.translation()(r) = d->xpos[3 * b + r];
  }
  return T;
}
}  // namespace

static_assert(is_gait_model_v<MujocoAdapter>, "the scripted gait can read MuJoCo's model");

TEST_CASE("MuJoCo adapter: its joint-space load is gravity's, by finite differences of the potential energy") {
  MujocoAdapter a = make(nullptr);
  ResetSpec r;
  r.q = Vector<double>(12);
  for (Index i = 0; i < 12; ++i) {
    const JointSpec& j = g1_description().joints[static_cast<std::size_t>(i)];
    r.q(i) = j.default_position + 0.15 * std::sin(1.7 * static_cast<double>(i) + 0.4);  // a pose off the default
  }
  a.reset(r);  // at rest: MuJoCo's bias forces are gravity's alone
  const mjModel* m = a.model();
  const MujocoModel& w = a.shared_model();
  std::unique_ptr<mjData, detail::MjDataDeleter> d(mj_makeData(m));
  const double eps = 1e-6;
  // the energy with joint j moved by h; `hold` >= 0: the base moved so that that foot stays put
  auto energy = [&](std::size_t j, double h, int hold) {
    std::copy(a.data()->qpos, a.data()->qpos + m->nq, d->qpos);
    mj_kinematics(m, d.get());
    const int fb = hold >= 0 ? w.foot_body[static_cast<std::size_t>(hold)] : 0;
    const Eigen::Isometry3d foot0 = body_transform(d.get(), fb), base0 = body_transform(d.get(), w.pelvis_body);
    d->qpos[w.qpos_joint[j]] += h;
    mj_kinematics(m, d.get());
    if (hold >= 0) {
      const Eigen::Isometry3d base1 = foot0 * body_transform(d.get(), fb).inverse() * base0;
      const Eigen::Quaterniond q(base1.linear());
      for (int k = 0; k < 3; ++k) d->qpos[w.qpos_base + k] = base1.translation()(k);
      d->qpos[w.qpos_base + 3] = q.w(), d->qpos[w.qpos_base + 4] = q.x(), d->qpos[w.qpos_base + 5] = q.y(), d->qpos[w.qpos_base + 6] = q.z();
      mj_kinematics(m, d.get());
      CHECK((body_transform(d.get(), fb).translation() - foot0.translation()).norm() < 1e-12);
    }
    return potential_energy(m, d.get());
  };
  std::array<Eigen::Matrix<double, 6, 6>, 2> H;
  std::array<double, 12> load{};
  // share 0: a leg in the air, the base fixed
  a.joint_space_model(H, load, {{0.0, 0.0}});
  for (std::size_t j = 0; j < 12; ++j) {
    const double fd = (energy(j, eps, -1) - energy(j, -eps, -1)) / (2 * eps);
    CHECK(load[j] == doctest::Approx(fd).epsilon(1e-5).scale(1.0));
  }
  // share 1: each leg carrying the whole robot on its held foot (the other leg's joints locked)
  for (int k = 0; k < 2; ++k) {
    std::array<double, 2> shares{};
    shares[static_cast<std::size_t>(k)] = 1.0;
    a.joint_space_model(H, load, shares);
    for (std::size_t i = 0; i < 6; ++i) {
      const std::size_t j = 6 * static_cast<std::size_t>(k) + i;
      const double fd = (energy(j, eps, k) - energy(j, -eps, k)) / (2 * eps);
      CHECK(load[j] == doctest::Approx(fd).epsilon(1e-5).scale(1.0));
      CHECK(std::abs(load[j]) < 400);  // a whole robot's weight on a leg, not garbage
    }
  }
  // the inertia: M's block of each leg, symmetric, positive definite, the rotors' armature in it
  for (const auto& h : H) {
    CHECK((h - h.transpose()).norm() < 1e-12);
    CHECK(Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>(h).eigenvalues().minCoeff() > 0);
    for (int i = 0; i < 6; ++i) CHECK(h(i, i) >= MujocoModelConfig{}.armature);
  }
  // half the share, half the way; a non-finite share counts as none
  std::array<double, 12> l0{}, l1{}, lh{}, lnan{};
  a.joint_space_model(H, l0, {{0.0, 0.0}});
  a.joint_space_model(H, l1, {{1.0, 1.0}});
  a.joint_space_model(H, lh, {{0.5, 0.5}});
  a.joint_space_model(H, lnan, {{std::nan(""), -3.0}});
  for (std::size_t k = 0; k < 2; ++k) {  // the body's weight on a leg is tens of N m at some joint
    double most = 0;
    for (std::size_t i = 0; i < 6; ++i) most = std::max(most, std::abs(l1[6 * k + i] - l0[6 * k + i]));
    CHECK(most > 10.0);
  }
  for (std::size_t j = 0; j < 12; ++j) {
    CHECK(lh[j] == doctest::Approx(0.5 * (l0[j] + l1[j])).epsilon(1e-12).scale(1.0));
    CHECK(lnan[j] == l0[j]);
  }
}

TEST_CASE("MuJoCo adapter: the scripted gait reads its model: it holds its planned height and lifts its first swing foot") {
  MujocoAdapter a = make(nullptr);
  a.reset(ResetSpec{});
  ScriptedGait g;
  g.reset(a);
  JointCommand cmd = JointCommand::zeros(12);
  double worst = 0;
  bool lifted = false;
  for (int i = 1; i <= 140; ++i) {  // 0.7 s: the settling double support, then single support on the left foot
    g.command(a, cmd);
    a.set_joint_command(cmd);
    a.step();
    const double t = static_cast<double>(i) * a.physics_dt();
    // the stance legs carry the weight as planned (the load's support share): the pelvis stays
    // at the planned height while it is lowered (without the share it sags 4 cm)
    if (t >= 0.1 && t <= 0.6) worst = std::max(worst, std::abs(a.base_pose().position.z() - g.planned_pelvis().z()));
    if (t >= 0.62) {
      lifted = !a.foot(1).contact && a.foot(0).contact;
      CHECK(a.foot(0).contact_force.z() > 0.8 * a.mass() * 9.81 * 0.5);
    }
  }
  CHECK(worst < 0.01);
  CHECK(lifted);
  CHECK(a.illegal_contacts() == 0);
  CHECK(a.divergences() == 0);
}
