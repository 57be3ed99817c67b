// SPDX-License-Identifier: BSD-3-Clause
// The vectorised environment (shapes, thread-count independence, auto-reset with the
// pre-reset critic observation, the curriculum) and the runway benchmark (Wilson intervals by
// hand, the zero action failing, the report).

#include "cmoe/io/benchmark_formats.hpp"
#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/vec_env.hpp"
#include "../support/alloc_counter.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

using namespace cmoe;

namespace {
SimVecEnvConfig small_env(Index n, Index threads) {
  SimVecEnvConfig c;
  c.n_envs = n;
  c.threads = threads;
  c.seed = 11;
  c.curriculum.n_levels = 3;
  c.curriculum.max_init_level = 2;
  c.tile.length = 4;
  c.tile.width = 4;
  c.tile.start_platform = 1.0;
  c.spawn_noise = 0.4;
  c.task.episode_seconds = 1.0;
  return c;
}
}  // namespace

TEST_CASE("the vectorised environment has the task's shapes and finite observations") {
  auto env = make_harness_vec_env<float>(small_env(8, 1));
  REQUIRE(env.ok());
  const EnvSpec s = env.value()->spec();
  CHECK(s.n_envs == 8);
  CHECK(s.n_actor_obs == 527);
  CHECK(s.n_critic_obs == 128);
  CHECK(s.n_actions == 12);
  Rng rng(1);
  EnvBuffers<float> b;
  env.value()->reset(rng, b);
  CHECK(b.actor_obs.allFinite());
  CHECK(b.critic_obs.allFinite());
  env.value()->step(Matrix<float>::Zero(12, 8), rng, b);
  CHECK(b.reward.allFinite());
  CHECK(b.next_critic_obs.allFinite());
}

TEST_CASE("results do not depend on the number of threads") {
  auto run = [](Index threads) {
    auto env = make_harness_vec_env<float>(small_env(6, threads));
    REQUIRE(env.ok());
    Rng rng(1);
    EnvBuffers<float> b;
    env.value()->reset(rng, b);
    Matrix<float> a(12, 6);
    for (int t = 0; t < 60; ++t) {
      for (Index e = 0; e < 6; ++e)
        for (Index j = 0; j < 12; ++j) a(j, e) = static_cast<float>(0.4 * std::sin(0.2 * t + j + e));
      env.value()->step(a, rng, b);
    }
    return b.actor_obs;
  };
  const Matrix<float> one = run(1), two = run(2), three = run(3);
  CHECK((one - two).cwiseAbs().maxCoeff() == 0.0f);
  CHECK((one - three).cwiseAbs().maxCoeff() == 0.0f);
}

TEST_CASE("observed actions: the next frame shows them, the step executes its own, then back to executed") {
  // two identical environments stepped with the same actions; one is told to show others
  const Index n = 3;
  auto a_env = make_harness_vec_env<float>(small_env(n, 1)), b_env = make_harness_vec_env<float>(small_env(n, 1));
  REQUIRE(a_env.ok());
  REQUIRE(b_env.ok());
  CHECK(a_env.value()->supports_observed_actions());
  const ObservationLayout L = make_observation_layout();
  const Index act = ObservationLayout::offset_of(L.frame, "last_action");
  REQUIRE(act >= 0);
  Rng ra(1), rb(1);
  EnvBuffers<float> a, b;
  a_env.value()->reset(ra, a);
  b_env.value()->reset(rb, b);
  Matrix<float> executed(12, n), shown(12, n);
  for (Index e = 0; e < n; ++e)
    for (Index j = 0; j < 12; ++j) {
      executed(j, e) = static_cast<float>(0.3 * std::sin(1.0 + j + 2.0 * e));
      shown(j, e) = static_cast<float>(-0.7 + 0.1 * j);
    }
  shown(4, 1) = std::numeric_limits<float>::quiet_NaN();  // taken as the step takes it: 0
  shown(5, 2) = 1e6f;                                      // clipped to the action clip
  CHECK_FALSE(b_env.value()->set_observed_actions(Matrix<float>::Zero(12, n + 1)));  // wrong shape: refused
  REQUIRE(b_env.value()->set_observed_actions(shown));
  a_env.value()->step(executed, ra, a);
  b_env.value()->step(executed, rb, b);
  const double clip = RobotDescription{}.action_clip;
  for (Index e = 0; e < n; ++e) {
    for (Index j = 0; j < 12; ++j) {
      double want = shown(j, e);
      if (!std::isfinite(want)) want = 0;
      want = std::clamp(want, -clip, clip);
      CHECK(b.actor_obs(act + j, e) == doctest::Approx(want * L.config.action_scale).epsilon(1e-6));
      CHECK(a.actor_obs(act + j, e) == doctest::Approx(executed(j, e) * L.config.action_scale).epsilon(1e-6));
    }
    // everything else is the same: the step executed `executed` in both
    for (Index i = 0; i < L.actor_size; ++i)
      if (i < act || i >= act + 12) CHECK(b.actor_obs(i, e) == a.actor_obs(i, e));
    CHECK(b.reward(0, e) == a.reward(0, e));
    CHECK((b.critic_obs.col(e).tail(L.critic_size - L.frame_size) - a.critic_obs.col(e).tail(L.critic_size - L.frame_size))
              .cwiseAbs()
              .maxCoeff() == 0.0f);
  }
  // the next step, not told: the executed actions again
  a_env.value()->step(executed, ra, a);
  b_env.value()->step(executed, rb, b);
  for (Index e = 0; e < n; ++e)
    for (Index j = 0; j < 12; ++j) CHECK(b.actor_obs(act + j, e) == a.actor_obs(act + j, e));
}

TEST_CASE("a finished episode restarts: the observation is the new episode's, the critic's "
          "next observation the old one's") {
  auto env = make_harness_vec_env<float>(small_env(4, 1));
  REQUIRE(env.ok());
  Rng rng(1);
  EnvBuffers<float> b;
  env.value()->reset(rng, b);
  bool seen_truncated = false, seen_terminated = false;
  for (int t = 0; t < 200 && !(seen_truncated && seen_terminated); ++t) {
    env.value()->step(Matrix<float>::Zero(12, 4), rng, b);
    for (Index e = 0; e < 4; ++e) {
      if (!b.done(e)) continue;
      seen_truncated = seen_truncated || b.truncated[static_cast<std::size_t>(e)];
      seen_terminated = seen_terminated || b.terminated[static_cast<std::size_t>(e)];
      CHECK_FALSE((b.terminated[static_cast<std::size_t>(e)] && b.truncated[static_cast<std::size_t>(e)]));
      // after the reset the history holds ten copies of the first frame
      for (Index k = 1; k < 10; ++k)
        CHECK((b.actor_obs.col(e).segment(45 * k, 45) - b.actor_obs.col(e).head(45)).cwiseAbs().maxCoeff() == 0.0f);
      // the critic saw where the old episode ended, not the new start
      CHECK((b.next_critic_obs.col(e) - b.critic_obs.col(e)).cwiseAbs().maxCoeff() > 0.0f);
    }
  }
  CHECK(seen_truncated);  // 1 s episodes time out
}

TEST_CASE("a vectorised step allocates nothing, auto-resets included") {
  if (!test::alloc_counting_available()) {
    MESSAGE("allocation counting unavailable in this build (sanitizer); skipped");
    return;
  }
  auto env = make_harness_vec_env<float>(small_env(6, 1));  // 1 s episodes: resets every 50 steps
  REQUIRE(env);
  Rng rng(3);
  EnvBuffers<float> b;
  env.value()->reset(rng, b);
  Matrix<float> a(12, 6);
  for (Index k = 0; k < a.size(); ++k) a.data()[k] = static_cast<float>(rng.uniform(-0.3, 0.3));
  env.value()->step(a, rng, b);  // (the first step sizes nothing more, but warm up anyway)
  long allocations = 0, ends = 0;
  {
    test::AllocationWindow w;
    for (int s = 0; s < 120; ++s) {
      env.value()->step(a, rng, b);
      for (Index e = 0; e < 6; ++e) ends += b.terminated[static_cast<std::size_t>(e)] || b.truncated[static_cast<std::size_t>(e)];
    }
    allocations = w.count();
  }
  CHECK(ends >= 6);
  CHECK(allocations == 0);
}

TEST_CASE("the curriculum demotes robots that do not walk") {
  SimVecEnvConfig c = small_env(12, 2);
  c.curriculum.n_levels = 5;
  c.curriculum.max_init_level = 4;
  c.task.episode_seconds = 0.5;
  c.task.commands.fixed = true;  // 0.8 m/s: standing still is far below 40 % of the target
  auto env = make_harness_vec_env<float>(c);
  REQUIRE(env.ok());
  Rng rng(1);
  EnvBuffers<float> b;
  env.value()->reset(rng, b);
  const double before = env.value()->mean_level();
  for (int t = 0; t < 100; ++t) env.value()->step(Matrix<float>::Zero(12, 12), rng, b);
  CHECK(before > 0.5);
  CHECK(env.value()->mean_level() < before);
}

TEST_CASE("bad environment configs are refused with the field named") {
  SimVecEnvConfig c = small_env(4, 1);
  c.threads = 0;
  auto r = make_harness_vec_env<float>(c);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message().find("threads") != std::string::npos);
  c = small_env(4, 1);
  c.spawn_noise = 5;
  CHECK_FALSE(make_harness_vec_env<float>(c).ok());
}

TEST_CASE("Wilson intervals match hand computation") {
  // z = 1.96: n = 10, k = 0 -> [0, z^2 / (n + z^2)]; k = n -> [n / (n + z^2), 1]
  const double z2 = 1.959963984540054 * 1.959963984540054;
  Interval i0 = wilson_interval(0, 10);
  CHECK(i0.low == doctest::Approx(0.0));
  CHECK(i0.high == doctest::Approx(z2 / (10 + z2)));
  Interval i10 = wilson_interval(10, 10);
  CHECK(i10.low == doctest::Approx(10 / (10 + z2)));
  CHECK(i10.high == doctest::Approx(1.0));
  // k = 5: centre 0.5, half-width z sqrt(0.025 + z^2 / 400) / (1 + z^2 / 10)
  Interval i5 = wilson_interval(5, 10);
  const double half = 1.959963984540054 * std::sqrt(0.025 + z2 / 400.0) / (1 + z2 / 10.0);
  CHECK(i5.low == doctest::Approx(0.5 - half));
  CHECK(i5.high == doctest::Approx(0.5 + half));
  CHECK(i5.low == doctest::Approx(0.2366).epsilon(1e-3));
  Interval none = wilson_interval(0, 0);
  CHECK(none.low == 0.0);
  CHECK(none.high == 1.0);
}

TEST_CASE("the zero action fails stairs up, gaps and hurdles on the benchmark") {
  BenchmarkConfig c;
  c.terrains = {TerrainType::StairsUp, TerrainType::Gap, TerrainType::Hurdle};
  c.robots = 40;
  c.runway_variants = 4;
  c.seconds = 10;
  c.threads = 2;
  auto rep = run_benchmark(c, [](Index) { return zero_controller(); });
  REQUIRE(rep.ok());
  REQUIRE(rep.value().terrains.size() == 3);
  for (const TerrainResult& t : rep.value().terrains) {
    INFO(std::string(to_string(t.terrain)));
    CHECK(t.robots == 40);
    CHECK(t.success_rate == 0.0);   // standing still is no success
    CHECK(t.mean_distance < 1.0);  // nowhere near the 8 m the command asks for
    CHECK(t.success_ci.low <= t.success_rate);
    CHECK(t.success_ci.high >= t.success_rate);
    Index ends = 0;
    for (Index n : t.ends) ends += n;
    CHECK(ends == 40);
    // every robot's episode, in robot order, consistent with the totals
    REQUIRE(t.episodes.size() == 40);
    Index successes = 0, left = 0;
    double progress = 0;
    for (std::size_t r = 0; r < 40; ++r) {
      const EpisodeRecord& e = t.episodes[r];
      CHECK(e.robot == static_cast<Index>(r));
      CHECK(e.runway == static_cast<Index>(r) % 4);
      CHECK(e.seconds <= 10.0 + 1e-9);
      successes += e.success ? 1 : 0;
      left += e.left_runway ? 1 : 0;
      progress += e.progress;
    }
    CHECK(successes == t.successes);
    CHECK(left == t.left_runway);
    CHECK(progress / 40 == doctest::Approx(t.mean_distance));
  }
  const io::Json j = io::benchmark_report_json(rep.value());
  CHECK(j["terrains"].size() == 3);
  CHECK(j["terrains"][0]["terrain"] == "stairs_up");
  REQUIRE(j["terrains"][0]["episodes"]["progress"].size() == 40);
  CHECK(j["terrains"][0]["episodes"]["progress"][7].get<double>() == rep.value().terrains[0].episodes[7].progress);
  CHECK(j["terrains"][0]["episodes"]["end"][7] == std::string(to_string(rep.value().terrains[0].episodes[7].end)));
  CHECK(j["config"]["robots"] == 40);
  REQUIRE(j["terrains"][0]["episodes"]["footfalls"].size() == 40);
  CHECK(j["terrains"][0]["episodes"]["slid"][7].get<double>() == rep.value().terrains[0].episodes[7].slid);
  CHECK(j["terrains"][0]["mean_footfalls"].get<double>() == rep.value().terrains[0].mean_footfalls);
  CHECK(io::benchmark_table(rep.value()).find("hurdle") != std::string::npos);
}

namespace {
// two feet whose contacts and positions a test sets
struct ScriptedFeet {
  std::array<FootContact, 2> f{};
  FootContact foot(Index k) const { return f[static_cast<std::size_t>(k)]; }
  void set(Index k, bool contact, double x) {
    f[static_cast<std::size_t>(k)].contact = contact;
    f[static_cast<std::size_t>(k)].position.x() = x;
  }
};
}  // namespace

TEST_CASE("the benchmark's feet: footfalls, and the distance feet on the ground moved forward") {
  ScriptedFeet h;
  h.set(0, true, 1.0);
  h.set(1, true, 1.1);
  detail::FeetTracker ft;
  ft.start(h);
  h.set(0, false, 1.05);  // foot 0 lifts and moves: no slide
  h.set(1, true, 1.12);   // foot 1 slides 0.02 m
  ft.observe(h);
  h.set(0, false, 1.3);
  ft.observe(h);
  h.set(0, true, 1.32);  // lands (a footfall), moving as it lands: not slid
  h.set(1, true, 1.09);  // slides back 0.03 m
  ft.observe(h);
  h.set(0, true, 1.35);  // slides 0.03 m
  ft.observe(h);
  CHECK(ft.footfalls == 1);
  CHECK(ft.slid == doctest::Approx(0.02 - 0.03 + 0.03));
  // a robot that stands still: its feet neither fall nor slide
  detail::FeetTracker still;
  still.start(h);
  for (int i = 0; i < 5; ++i) still.observe(h);
  CHECK(still.footfalls == 0);
  CHECK(still.slid == 0.0);
}

TEST_CASE("the benchmark is deterministic per seed and refuses bad configs") {
  BenchmarkConfig c;
  c.terrains = {TerrainType::Discrete};
  c.robots = 12;
  c.seconds = 3;
  auto a = run_benchmark(c, [](Index) { return zero_controller(); });
  c.threads = 3;
  auto b = run_benchmark(c, [](Index) { return zero_controller(); });
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  CHECK(a.value().terrains[0].mean_distance == b.value().terrains[0].mean_distance);
  CHECK(a.value().terrains[0].successes == b.value().terrains[0].successes);
  // comparing a run with itself: every outcome agrees, no progress differs
  Result<std::vector<BenchmarkAgreement>> g = compare_benchmarks(a.value(), b.value());
  REQUIRE(g);
  CHECK(g.value()[0].same_outcome == 12);
  CHECK(g.value()[0].mean_abs_progress_difference == 0.0);
  CHECK(g.value()[0].mean_progress_first == doctest::Approx(a.value().terrains[0].mean_distance));
  BenchmarkReport other = a.value();
  other.terrains[0].episodes.pop_back();
  CHECK_FALSE(compare_benchmarks(a.value(), other));
  // the generic entry point over the harness gives the same episodes
  auto generic = run_benchmark_on<KinematicHarness>(c, [](Index) { return zero_controller(); },
                                                    detail::harness_maker(HarnessConfig{}), g1_description());
  REQUIRE(generic);
  for (std::size_t r = 0; r < 12; ++r)
    CHECK(generic.value().terrains[0].episodes[r].progress == a.value().terrains[0].episodes[r].progress);
  c.robots = 0;
  CHECK_FALSE(run_benchmark(c, [](Index) { return zero_controller(); }).ok());
  c = BenchmarkConfig{};
  c.difficulty = 2;
  CHECK_FALSE(validate(c).ok());
  for (Index d : {Index(-1), Index(65)}) {
    c = BenchmarkConfig{};
    c.action_delay_max = d;
    REQUIRE_FALSE(validate(c).ok());
    CHECK(validate(c).error().path == "action_delay_max");
  }
  c.action_delay_max = 0;
  CHECK(validate(c).ok());
  CHECK(io::benchmark_report_json(BenchmarkReport{c, {}})["config"]["action_delay_max"] == 0);
}
