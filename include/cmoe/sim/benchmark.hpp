// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The paper's benchmark on the kinematic harness: per terrain a 3 m x 18 m runway, a forward
/// command of 0.8 m/s for 20 s, at least 500 robots; the success rate with a 95 % Wilson
/// interval, the mean travel distance (forward progress) and the mean speed.
///
/// What the paper leaves open is a parameter here, stated in every report: the runway's
/// difficulty; the spawn spread; the number of runway variants the robots are spread over (the
/// features' random parts differ between variants); whether observation noise, height-map
/// noise and domain randomisation stay on; whether leaving the runway sideways fails; the tilt
/// limit (the code's 1 rad by default; the paper's "1 degree" as 0.01745); how far a robot must
/// get. A run succeeds when it lasts the whole time without a termination, stays on the runway
/// and makes at least `success_progress` of the commanded distance (standing still for 20 s is
/// not a success).
///
/// A controller is a batch policy: actor observations (n_obs x B) in, actions (n_actions x B)
/// out; `model_controller` wraps an ActorCritic (the action mean). Each thread runs one batch
/// of its share of the robots, so a report is the same for the same seed and thread count; on
/// another thread count a policy's batched inference rounds a column differently (by about
/// an ulp of float: the matrix products' blocking depends on the batch's width), and the
/// closed loop can carry that into a robot's outcome. A controller whose columns do not depend
/// on the batch (the zero action, the scripted gait) gives the same report on any thread
/// count. `run_benchmark_scripted` runs the scripted gait (sim/scripted_gait.hpp) instead, at
/// the physics rate, `run_benchmark_expert` a gait expert's labels as the actions, and
/// `run_benchmark_handover` a controller first and the expert's labels from a given time.
///
/// A `BenchmarkObserver` sees every robot after every policy step (position, time, which
/// thread's controller acted for it and in which column): with `model_controller`'s gate
/// output it records gate activations per step (analysis/gate_recording.hpp). `run_course`
/// runs the same on a mixed course (`make_course`; the paper's `paper_mixed_course()`).
///
/// The configuration and the report's types are in sim/benchmark_report.hpp, for code that
/// only reads or writes reports.

#include "cmoe/core/angle.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/policy/actor_critic.hpp"
#include "cmoe/robot/robot_state.hpp"
#include "cmoe/sim/benchmark_report.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/reactive_gait.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "cmoe/terrain/generators.hpp"

#include <algorithm>   // max, min
#include <array>       // array
#include <cmath>       // abs, sqrt
#include <functional>  // function
#include <memory>      // shared_ptr
#include <string>      // string
#include <thread>      // thread
#include <type_traits>  // conditional_t, is_copy_constructible_v, is_same
#include <vector>      // vector

namespace cmoe {

/// A batch controller: actions (n_actions x B) for actor observations (n_obs x B).
using BatchController = std::function<void(const Matrix<float>& obs, Matrix<float>& actions)>;

/// The action mean of a model (inference workspace sized for `max_batch`). The returned
/// callable owns a copy of the model; it is not thread-safe (one per thread). `ablation`
/// removes an expert (the paper's ablation, moe/mixture.hpp); `gates`, when given,
/// receives the gate weights of every call (n_experts x batch; Base: ones), for an observer
/// that records them (BenchmarkObserver; it must outlive the controller).
inline BatchController model_controller(const ActorCritic<float>& model, Index max_batch, const ExpertAblation& ablation = {},
                                        Matrix<float>* gates = nullptr) {
  auto m = std::make_shared<ActorCritic<float>>(model);
  auto ws = std::make_shared<ActorCriticWorkspace<float>>(make_workspace(*m, max_batch, WorkspaceKind::Inference));
  return [m, ws, ablation, gates](const Matrix<float>& obs, Matrix<float>& actions) {
    actions = act(*m, *ws, obs, ablation);
    if (gates) *gates = gate_weights(*ws);
  };
}

/// The zero action (the default pose held by the PD).
inline BatchController zero_controller() {
  return [](const Matrix<float>& obs, Matrix<float>& actions) { actions.setZero(12, obs.cols()); };
}

/// Builds the adapter a robot walks one runway in (called from the benchmark's threads).
template <class A>
using AdapterMaker = std::function<A(const std::shared_ptr<const Heightfield>& runway)>;

namespace detail {
// one terrain's robots, start to end, each in an adapter from `make_adapter`;
// controller_for(thread) gives each thread its controller (gait: the scripted gait's
// configuration instead, on the harness only)
// what else a terrain's run takes: the scripted gait's configuration instead of a controller
// (gait models only), an observer, a runway maker instead of the terrain's runways (a course)
struct TerrainRunOptions {
  const ScriptedGaitConfig* gait = nullptr;
  const BenchmarkObserver* observe = nullptr;
  std::function<Heightfield(Rng&)> runway;
  std::string name;
  GaitKind gait_kind = GaitKind::Scripted;  ///< with `gait`: which gait runs it
  const GaitExpertConfig* expert = nullptr;  ///< the gait expert's labels as the actions (run_benchmark_expert)
  /// With `expert` (or `gait`) and a controller: the controller drives this long, the expert
  /// following, and its labels from then on (or the gait, started at the handover from the
  /// state the controller left; run_benchmark_handover). 0: the expert or gait from the start.
  double handover_seconds = 0;
};

// one robot's feet, read before every physics step: its footfalls, and how far forward its
// feet moved while they stayed on the ground
struct FeetTracker {
  std::array<bool, 2> down{{false, false}};
  std::array<double, 2> x{{0.0, 0.0}};
  Index footfalls = 0;
  double slid = 0;  // summed over the feet

  template <class A>
  void start(const A& h) {
    for (Index k = 0; k < 2; ++k) {
      const FootContact f = h.foot(k);
      down[static_cast<std::size_t>(k)] = f.contact;
      x[static_cast<std::size_t>(k)] = f.position.x();
    }
  }
  template <class A>
  void observe(const A& h) {
    for (Index k = 0; k < 2; ++k) {
      const std::size_t j = static_cast<std::size_t>(k);
      const FootContact f = h.foot(k);
      if (f.contact && down[j]) slid += f.position.x() - x[j];
      if (f.contact && !down[j]) ++footfalls;
      down[j] = f.contact;
      x[j] = f.position.x();
    }
  }
};

template <class A>
TerrainResult run_terrain(const BenchmarkConfig& c, const RobotDescription& robot, const AdapterMaker<A>& make_adapter,
                          TerrainType t, Index terrain_index, const std::function<BatchController(Index)>& controller_for,
                          const TerrainRunOptions& opt = {}) {
  const ScriptedGaitConfig* gait = opt.gait;
  const GaitExpertConfig* expert = opt.expert;
  // (the gait expert runs its look-ahead on a copy of the simulator; an adapter that cannot run
  // the gait or the expert would leave its robots standing, unstepped)
  constexpr bool can_label = is_gait_model_v<A> && std::is_copy_constructible_v<A>;
  CMOE_ASSERT(is_gait_model_v<A> || gait == nullptr, "run_terrain: the gait needs a gait model");
  CMOE_ASSERT(can_label || expert == nullptr, "run_terrain: the gait expert needs a gait model that can be copied");
  TerrainResult res;
  res.terrain = t;
  res.name = opt.name.empty() ? std::string(to_string(t)) : opt.name;
  res.robots = c.robots;
  // the runways
  std::vector<std::shared_ptr<const Heightfield>> runways;
  Rng trng(c.seed * 1000003ull + static_cast<std::uint64_t>(terrain_index) * 7919ull + 17ull);
  for (Index v = 0; v < c.runway_variants; ++v)
    runways.push_back(std::make_shared<Heightfield>(opt.runway ? opt.runway(trng) : make_runway(t, c.difficulty, trng).field));
  TaskConfig tc;
  tc.commands.fixed = true;
  tc.commands.fixed_vx = c.speed;
  tc.commands.fixed_vy = 0;
  tc.commands.fixed_heading = 0;
  tc.obs_noise.enabled = c.observation_noise;
  tc.height_noise_enabled = c.height_noise;
  tc.randomization.enabled = c.randomization;
  tc.termination.tilt_limit = c.tilt_limit;
  tc.episode_seconds = c.seconds;
  tc.action_delay_max = c.action_delay_max;
  const Index N = c.robots, T = std::min(c.threads, N);
  std::vector<double> progress(static_cast<std::size_t>(N), 0.0), walked(static_cast<std::size_t>(N), 0.0);
  std::vector<int> end(static_cast<std::size_t>(N), 0), left(static_cast<std::size_t>(N), 0);
  std::vector<double> handover_tilt(static_cast<std::size_t>(N), -1.0);
  std::vector<FeetTracker> feet(static_cast<std::size_t>(N));
  auto work = [&](Index thread, Index lo, Index hi) {
    const Index B = hi - lo;
    if (B <= 0) return;
    // (a handover: the controller first, then the expert's labels or the gait)
    const Index handover_steps =
        (expert || gait) && controller_for ? static_cast<Index>(std::lround(opt.handover_seconds / robot.policy_dt())) : 0;
    BatchController ctl = (gait || expert) && handover_steps == 0 ? BatchController() : controller_for(thread);
    std::vector<WalkingGait> gaits;
    std::vector<std::conditional_t<can_label, GaitExpert<A>, char>> experts;
    std::vector<A> sims;
    std::vector<LocomotionTask<A>> tasks;
    std::vector<Rng> rngs;
    sims.reserve(static_cast<std::size_t>(B));
    tasks.reserve(static_cast<std::size_t>(B));
    for (Index i = 0; i < B; ++i) {
      const Index r = lo + i;
      sims.push_back(make_adapter(runways[static_cast<std::size_t>(r % c.runway_variants)]));
      tasks.emplace_back(tc, robot);
      (void)tasks.back().bind(sims.back());
      rngs.emplace_back(c.seed * 0x9e3779b97f4a7c15ull + static_cast<std::uint64_t>(terrain_index) * 1000003ull +
                        static_cast<std::uint64_t>(r) + 1);
      EpisodeSpec sp;
      sp.x = c.spawn_x;
      sp.y = 1.5 + rngs.back().uniform(-0.5, 0.5) * c.spawn_spread_y;
      sp.terrain = t;
      sp.level = 0;
      sp.difficulty = c.difficulty;
      tasks.back().reset(sims.back(), sp, rngs.back());
      feet[static_cast<std::size_t>(r)].start(sims.back());
      if constexpr (is_gait_model_v<A>) {
        if (gait) {
          gaits.emplace_back(*gait, opt.gait_kind);
          gaits.back().reset(sims.back());
        }
      }
      if constexpr (can_label) {
        if (expert) {
          experts.emplace_back(*expert);
          experts.back().reset(sims.back());
        }
      }
    }
    const Index n_obs = tasks.front().layout().actor_size, n_act = robot.n_joints();
    Matrix<float> obs(n_obs, B), actions(n_act, B);
    std::vector<char> alive(static_cast<std::size_t>(B), 1);
    Vector<float> o(n_obs);
    Vector<double> a(n_act);
    const Index steps = static_cast<Index>(std::lround(c.seconds / robot.policy_dt()));
    for (Index s = 0; s < steps; ++s) {
      const bool policy_acts = (!gait && !expert) || s < handover_steps;
      if (policy_acts) {
        for (Index i = 0; i < B; ++i) {
          tasks[static_cast<std::size_t>(i)].actor_observation(o);
          obs.col(i) = o;
        }
        ctl(obs, actions);
      }
      bool any = false;
      for (Index i = 0; i < B; ++i) {
        const std::size_t k = static_cast<std::size_t>(i), g = static_cast<std::size_t>(lo + i);
        if (!alive[k]) continue;
        if (s == handover_steps && s > 0 && !policy_acts) {  // (the state the controller left)
          const Eigen::Vector3d pg = projected_gravity_wxyz(sims[k].base_pose().quat_wxyz);
          handover_tilt[g] = pg.z() > 0 ? kPi : base_tilt(pg);  // (upside down: pi)
        }
        StepOutcome out;
        FeetTracker& ft = feet[g];
        if constexpr (is_gait_model_v<A>) {
          if (gait && !policy_acts) {
            a.setZero();
            WalkingGait& sg = gaits[k];
            if (s == handover_steps && s > 0) sg.reset(sims[k]);  // (taking over)
            out = tasks[k].step_with_commands(
                sims[k], a,
                [&sg, &ft](const A& h, JointCommand& cmd) {
                  ft.observe(h);
                  sg.command(h, cmd);
                },
                rngs[k]);
          }
        }
        // before every physics step: the feet read, and the expert, where there is one, following
        // (whoever drives)
        auto follow = [&](const A& h, JointCommand&) {
          ft.observe(h);
          if constexpr (can_label) {
            if (expert) experts[k].observe(h);
          }
        };
        if constexpr (can_label) {
          if (expert && !policy_acts) {
            // the label at the policy step's start, executed as a policy's action
            experts[k].label(sims[k], robot, a, &tasks[k].state().action, tasks[k].action_delay());
            out = tasks[k].step_with_commands(sims[k], a, follow, rngs[k]);
          }
        }
        if (policy_acts) {
          for (Index j = 0; j < n_act; ++j) a(j) = actions.rows() == n_act ? static_cast<double>(actions(j, i)) : 0.0;
          // (the PD command as the action gives it)
          out = tasks[k].step_with_commands(sims[k], a, follow, rngs[k]);
        }
        progress[g] = tasks[k].progress();
        walked[g] = tasks[k].episode_time();
        if (opt.observe && *opt.observe) {
          BenchmarkStep st;
          st.terrain_index = terrain_index;
          st.robot = lo + i;
          st.thread = thread;
          st.column = i;
          st.step = s + 1;
          st.time = walked[g];
          st.position = tasks[k].state().base_position;
          st.progress = progress[g];
          (*opt.observe)(st);
        }
        const bool off = c.leaving_runway_fails && std::abs(tasks[k].state().base_position.y() - 1.5) > 1.5;
        if (out.terminated || out.truncated || off) {
          alive[k] = 0;
          end[g] = static_cast<int>(out.end);
          left[g] = off ? 1 : 0;
        } else {
          any = true;
        }
      }
      if (!any) break;
    }
  };
  const Index chunk = (N + T - 1) / T;
  std::vector<std::thread> pool;
  for (Index th = 1; th < T; ++th) pool.emplace_back(work, th, th * chunk, std::min(N, (th + 1) * chunk));
  work(0, 0, std::min(N, chunk));
  for (auto& p : pool) p.join();
  double sum = 0, sum2 = 0, speed = 0, footfalls = 0, slid = 0;
  res.episodes.resize(static_cast<std::size_t>(N));
  for (Index r = 0; r < N; ++r) {
    const std::size_t g = static_cast<std::size_t>(r);
    const bool ok = end[g] == static_cast<int>(EpisodeEnd::TimeOut) && !left[g] &&
                    progress[g] >= c.success_progress * c.speed * c.seconds;
    EpisodeRecord& e = res.episodes[g];
    e.robot = r;
    e.runway = r % c.runway_variants;
    e.success = ok;
    e.left_runway = left[g] != 0;
    e.end = static_cast<EpisodeEnd>(end[g]);
    e.progress = progress[g];
    e.seconds = walked[g];
    e.footfalls = feet[g].footfalls;
    e.slid = 0.5 * feet[g].slid;
    e.handover_tilt = handover_tilt[g];
    footfalls += static_cast<double>(e.footfalls);
    slid += e.slid;
    res.successes += ok ? 1 : 0;
    res.ends[static_cast<std::size_t>(end[g])] += 1;
    res.left_runway += left[g];
    sum += progress[g];
    sum2 += progress[g] * progress[g];
    speed += walked[g] > 0 ? progress[g] / walked[g] : 0.0;
  }
  const double n = static_cast<double>(N);
  res.success_rate = static_cast<double>(res.successes) / n;
  res.success_ci = wilson_interval(res.successes, N);
  res.mean_distance = sum / n;
  res.distance_std = std::sqrt(std::max(0.0, sum2 / n - res.mean_distance * res.mean_distance));
  res.mean_speed = speed / n;
  res.mean_footfalls = footfalls / n;
  res.mean_slid = slid / n;
  return res;
}

// the harness on a runway (generated here, so already valid)
inline AdapterMaker<KinematicHarness> harness_maker(const HarnessConfig& hc) {
  return [hc](const std::shared_ptr<const Heightfield>& runway) {
    KinematicHarness k(hc);
    k.set_validated_terrain(runway);
    return k;
  };
}
}  // namespace detail

/// Runs the benchmark with the scripted gait (one per robot, reset with it) as the controller;
/// with GaitKind::Reactive, the reactive gait with the same configuration (sim/reactive_gait.hpp).
inline Result<BenchmarkReport> run_benchmark_scripted(const BenchmarkConfig& c, const ScriptedGaitConfig& gait,
                                                      const HarnessConfig& hc = {}, GaitKind kind = GaitKind::Scripted) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(hc); !s) return s.error();
  if (Status s = validate(gait); !s) return s.error();
  BenchmarkReport rep;
  rep.config = c;
  for (std::size_t i = 0; i < c.terrains.size(); ++i)
    rep.terrains.push_back(
        detail::run_terrain<KinematicHarness>(c, hc.robot, detail::harness_maker(hc), c.terrains[i], static_cast<Index>(i), {},
                                              detail::TerrainRunOptions{&gait, nullptr, {}, {}, kind}));
  return rep;
}

/// Runs the benchmark with a gait expert's labels as the actions (sim/gait_expert.hpp; one
/// expert per robot, reset with it): at every policy step the label at the robot's state goes
/// through the task's action path like a policy's action (its delay, gain factors and clip),
/// and the expert follows every physics step. A policy that imitated those labels exactly
/// would walk like this, whatever its observations: the target of the imitation chains
/// (tools/dagger.sh), where `run_benchmark_scripted` runs the teacher's gait itself at the
/// physics rate.
inline Result<BenchmarkReport> run_benchmark_expert(const BenchmarkConfig& c, const GaitExpertConfig& expert,
                                                   const HarnessConfig& hc = {}) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(hc); !s) return s.error();
  if (Status s = validate(expert); !s) return s.error();
  BenchmarkReport rep;
  rep.config = c;
  for (std::size_t i = 0; i < c.terrains.size(); ++i) {
    detail::TerrainRunOptions opt;
    opt.expert = &expert;
    rep.terrains.push_back(detail::run_terrain<KinematicHarness>(c, hc.robot, detail::harness_maker(hc), c.terrains[i],
                                                                 static_cast<Index>(i), {}, opt));
  }
  return rep;
}

namespace detail {
// the handover's runs (run_benchmark_handover): `opt` names the expert or the gait
inline Result<BenchmarkReport> run_handover(const BenchmarkConfig& c, const std::function<BatchController(Index)>& controller_for,
                                            TerrainRunOptions opt, double handover_seconds, const HarnessConfig& hc) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(hc); !s) return s.error();
  if (!controller_for) return make_error(ErrorCode::InvalidArgument, "run_benchmark_handover", "a controller", "empty");
  if (!(handover_seconds >= 0 && handover_seconds <= c.seconds))
    return make_error(ErrorCode::OutOfRange, "handover_seconds", "in [0, the episode's seconds]", std::to_string(handover_seconds));
  opt.handover_seconds = handover_seconds;
  BenchmarkReport rep;
  rep.config = c;
  for (std::size_t i = 0; i < c.terrains.size(); ++i)
    rep.terrains.push_back(
        run_terrain<KinematicHarness>(c, hc.robot, harness_maker(hc), c.terrains[i], static_cast<Index>(i), controller_for, opt));
  return rep;
}
}  // namespace detail

/// A controller's robots handed over to the gait expert: `controller_for(thread)`'s controller
/// drives each robot for `handover_seconds`, the expert following every physics step, and the
/// expert's labels are the actions from then on (run_benchmark_expert's, from the states the
/// controller left). It asks whether the expert's labels go on from a policy's states, which
/// imitation by DAgger takes for granted. A robot that ended before the handover ends there.
inline Result<BenchmarkReport> run_benchmark_handover(const BenchmarkConfig& c,
                                                      const std::function<BatchController(Index)>& controller_for,
                                                      const GaitExpertConfig& expert, double handover_seconds,
                                                      const HarnessConfig& hc = {}) {
  if (Status s = validate(expert); !s) return s.error();
  detail::TerrainRunOptions opt;
  opt.expert = &expert;
  return detail::run_handover(c, controller_for, opt, handover_seconds, hc);
}

/// The same handed over to a gait at the physics rate (run_benchmark_scripted's), started at
/// the handover from the state the controller left: do the gait's own commands go on from a
/// policy's states?
inline Result<BenchmarkReport> run_benchmark_handover(const BenchmarkConfig& c,
                                                      const std::function<BatchController(Index)>& controller_for,
                                                      const ScriptedGaitConfig& gait, GaitKind kind, double handover_seconds,
                                                      const HarnessConfig& hc = {}) {
  if (Status s = validate(gait); !s) return s.error();
  detail::TerrainRunOptions opt;
  opt.gait = &gait;
  opt.gait_kind = kind;
  return detail::run_handover(c, controller_for, opt, handover_seconds, hc);
}

/// Runs the benchmark; `controller_for(thread)` builds each thread's controller; `observe`, when
/// set, sees every robot after every policy step.
inline Result<BenchmarkReport> run_benchmark(const BenchmarkConfig& c, const std::function<BatchController(Index)>& controller_for,
                                             const HarnessConfig& hc = {}, const BenchmarkObserver& observe = {}) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(hc); !s) return s.error();
  if (!controller_for) return make_error(ErrorCode::InvalidArgument, "run_benchmark", "a controller", "empty");
  BenchmarkReport rep;
  rep.config = c;
  for (std::size_t i = 0; i < c.terrains.size(); ++i)
    rep.terrains.push_back(detail::run_terrain<KinematicHarness>(c, hc.robot, detail::harness_maker(hc), c.terrains[i],
                                                                 static_cast<Index>(i), controller_for,
                                                                 detail::TerrainRunOptions{nullptr, &observe, {}, {}}));
  return rep;
}

/// The benchmark's robots on a course of segments (make_course; the paper's mixed course is
/// `paper_mixed_course()`), `c.runway_variants` draws of it; everything else as run_benchmark.
/// The robots start at `c.spawn_x`, on the first segment's platform.
inline Result<CourseRun> run_course(const BenchmarkConfig& c, const std::vector<CourseSegment>& segments,
                                    const std::function<BatchController(Index)>& controller_for, const HarnessConfig& hc = {},
                                    const BenchmarkObserver& observe = {}) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(hc); !s) return s.error();
  if (!controller_for) return make_error(ErrorCode::InvalidArgument, "run_course", "a controller", "empty");
  if (segments.empty()) return make_error(ErrorCode::InvalidArgument, "segments", "at least one", "none");
  for (std::size_t i = 0; i < segments.size(); ++i)
    if (!(segments[i].length >= 2.0 && segments[i].length <= 100.0))
      return make_error(ErrorCode::OutOfRange, "segments[" + std::to_string(i) + "].length", "in [2, 100] m",
                        std::to_string(segments[i].length));
  CourseRun run;
  {
    Rng probe(1);  // the starts depend on the lengths only
    (void)make_course(segments, probe, &run.segment_x);
  }
  detail::TerrainRunOptions o{nullptr, &observe, [segments](Rng& rng) { return make_course(segments, rng); }, "course"};
  run.result = detail::run_terrain<KinematicHarness>(c, hc.robot, detail::harness_maker(hc), TerrainType::Flat, 0, controller_for, o);
  return run;
}

/// Runs the benchmark in any simulator: `make_adapter(runway)` builds each robot's adapter (from
/// the benchmark's threads: it must be safe to call concurrently) for robot description `robot`.
/// The runways, spawn points and random streams are the harness benchmark's, so the same
/// controller's episodes can be compared robot by robot (`EpisodeRecord`).
template <class A>
Result<BenchmarkReport> run_benchmark_on(const BenchmarkConfig& c, const std::function<BatchController(Index)>& controller_for,
                                         const AdapterMaker<A>& make_adapter, const RobotDescription& robot,
                                         const BenchmarkObserver& observe = {}) {
  static_assert(check_simulator_adapter<A>(), "run_benchmark_on needs a simulator adapter");
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(robot); !s) return s.error();
  if (!make_adapter || !controller_for)
    return make_error(ErrorCode::InvalidArgument, "run_benchmark_on", "an adapter maker and a controller", "empty");
  BenchmarkReport rep;
  rep.config = c;
  for (std::size_t i = 0; i < c.terrains.size(); ++i)
    rep.terrains.push_back(detail::run_terrain<A>(c, robot, make_adapter, c.terrains[i], static_cast<Index>(i), controller_for,
                                                  detail::TerrainRunOptions{nullptr, &observe, {}, {}}));
  return rep;
}

/// The same with the scripted gait as the controller, in any simulator the gait can walk
/// (`is_gait_model_v<A>`): one gait per robot, reset with it, commanding every physics step.
template <class A>
Result<BenchmarkReport> run_benchmark_scripted_on(const BenchmarkConfig& c, const ScriptedGaitConfig& gait,
                                                  const AdapterMaker<A>& make_adapter, const RobotDescription& robot,
                                                  GaitKind kind = GaitKind::Scripted) {
  static_assert(check_simulator_adapter<A>(), "run_benchmark_scripted_on needs a simulator adapter");
  static_assert(is_gait_model_v<A>, "run_benchmark_scripted_on needs an adapter the scripted gait can read (is_gait_model_v)");
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(robot); !s) return s.error();
  if (Status s = validate(gait); !s) return s.error();
  if (!make_adapter) return make_error(ErrorCode::InvalidArgument, "run_benchmark_scripted_on", "an adapter maker", "empty");
  BenchmarkReport rep;
  rep.config = c;
  for (std::size_t i = 0; i < c.terrains.size(); ++i)
    rep.terrains.push_back(detail::run_terrain<A>(c, robot, make_adapter, c.terrains[i], static_cast<Index>(i), {},
                                                  detail::TerrainRunOptions{&gait, nullptr, {}, {}, kind}));
  return rep;
}

}  // namespace cmoe
