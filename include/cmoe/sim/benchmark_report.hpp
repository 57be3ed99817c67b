// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The benchmark's configuration and results, without the runner: what a report holds
/// (`BenchmarkReport`: per terrain the success rate with its Wilson interval, the distances and
/// every robot's episode; `CourseRun` for a mixed course), what an observer sees
/// (`BenchmarkStep`) and how two reports agree robot by robot (`compare_benchmarks`). For
/// code that reads, writes or compares reports (io/benchmark_formats.hpp,
/// analysis/gate_recording.hpp) without compiling the harness; sim/benchmark.hpp runs the
/// benchmark and includes this header.

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/sim/locomotion_task.hpp"  // EpisodeEnd
#include "cmoe/terrain/generators.hpp"   // TerrainType, kPaperTerrains

#include <algorithm>   // max, min
#include <array>       // array
#include <cmath>       // sqrt, abs, isfinite
#include <cstdint>     // uint64_t
#include <functional>  // function
#include <iterator>    // begin, end
#include <string>      // string, to_string
#include <vector>      // vector

namespace cmoe {

/// The Wilson score interval of k successes in n trials at normal quantile z (1.96: 95 %).
struct Interval {
  double low = 0, high = 0;
};
inline Interval wilson_interval(Index k, Index n, double z = 1.959963984540054) noexcept {
  if (n <= 0) return {0.0, 1.0};
  const double nn = static_cast<double>(n), p = static_cast<double>(k) / nn, z2 = z * z;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn)) / (1 + z2 / nn);
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

struct BenchmarkConfig {
  std::vector<TerrainType> terrains{std::begin(kPaperTerrains), std::end(kPaperTerrains)};
  double difficulty = 0.5;   ///< every runway's
  Index robots = 500;        ///< per terrain
  Index runway_variants = 10;  ///< runways per terrain the robots are spread over
  double speed = 0.8;        ///< forward command (m/s)
  double seconds = 20.0;
  double spawn_x = 1.0;      ///< on the 2 m start platform (m)
  double spawn_spread_y = 0.5;  ///< U(+-spread / 2) around the runway's centre line (m)
  bool observation_noise = true;
  bool height_noise = true;
  bool randomization = false;  ///< pushes, disturbances, gain factors off by default
  bool leaving_runway_fails = true;
  double tilt_limit = 1.0;
  double success_progress = 0.5;  ///< fraction of speed x seconds a success must cover
  /// the task's action delay, drawn per robot in [0, max] physics steps (TaskConfig's; 3, as
  /// in training, by default)
  Index action_delay_max = 3;
  Index threads = 1;
  std::uint64_t seed = 1;
};

inline Status validate(const BenchmarkConfig& c) {
  if (c.terrains.empty()) return make_error(ErrorCode::InvalidArgument, "terrains", "at least one", "none");
  if (c.robots < 1 || c.robots > (Index(1) << 20))
    return make_error(ErrorCode::OutOfRange, "robots", "in [1, 2^20]", std::to_string(c.robots));
  if (c.runway_variants < 1 || c.runway_variants > 10000)
    return make_error(ErrorCode::OutOfRange, "runway_variants", "in [1, 10000]", std::to_string(c.runway_variants));
  if (!(c.difficulty >= 0 && c.difficulty <= 1))
    return make_error(ErrorCode::OutOfRange, "difficulty", "in [0, 1]", std::to_string(c.difficulty));
  if (!(c.seconds > 0 && c.seconds <= 3600) || !std::isfinite(c.speed))
    return make_error(ErrorCode::OutOfRange, "seconds/speed", "seconds in (0, 3600], finite speed", "invalid");
  if (!(c.tilt_limit > 0 && c.tilt_limit <= 3.2))
    return make_error(ErrorCode::OutOfRange, "tilt_limit", "in (0, pi]", std::to_string(c.tilt_limit));
  if (c.threads < 1 || c.threads > 256)
    return make_error(ErrorCode::OutOfRange, "threads", "in [1, 256]", std::to_string(c.threads));
  if (c.action_delay_max < 0 || c.action_delay_max > 64)
    return make_error(ErrorCode::OutOfRange, "action_delay_max", "in [0, 64] physics steps", std::to_string(c.action_delay_max));
  if (!(c.success_progress >= 0 && c.success_progress <= 1))
    return make_error(ErrorCode::OutOfRange, "success_progress", "in [0, 1]", std::to_string(c.success_progress));
  return {};
}

/// One robot's episode.
struct EpisodeRecord {
  Index robot = 0, runway = 0;  ///< its index, and the runway variant it walked
  bool success = false, left_runway = false;
  EpisodeEnd end = EpisodeEnd::None;
  double progress = 0;          ///< forward progress (m)
  double seconds = 0;           ///< how long it lasted (s)
  /// Feet put down after they had left the ground (touchdowns, read at the physics rate).
  Index footfalls = 0;
  /// How far forward the feet moved while on the ground, per foot (m): a robot that steps
  /// slides little; one whose feet slide (the harness lets a foot on the ground follow its
  /// leg where the two legs disagree) can make progress with few footfalls.
  double slid = 0;
  /// A handover's (run_benchmark_handover): the base's tilt when the expert or the gait took
  /// over, the larger of |roll| and |pitch| (rad), as the task's tilt limit reads them; -1 where
  /// there was no handover or the episode had ended before it.
  double handover_tilt = -1;
};

/// The result on one terrain.
struct TerrainResult {
  TerrainType terrain = TerrainType::Flat;
  std::string name;  ///< what the tables call it: the terrain's name, or a course's
  Index robots = 0, successes = 0;
  double success_rate = 0;
  Interval success_ci;
  double mean_distance = 0, distance_std = 0;  ///< forward progress (m)
  double mean_speed = 0;                       ///< progress / time walked (m/s)
  double mean_footfalls = 0, mean_slid = 0;    ///< per robot (EpisodeRecord)
  std::array<Index, 5> ends{};                 ///< episodes by EpisodeEnd (TimeOut = lasted)
  Index left_runway = 0;
  std::vector<EpisodeRecord> episodes;         ///< every robot's, in robot order
};

struct BenchmarkReport {
  BenchmarkConfig config;
  std::vector<TerrainResult> terrains;
};

/// One robot after one policy step, as a benchmark observer sees it.
struct BenchmarkStep {
  Index terrain_index = 0;  ///< into the run's terrains (0 for a course)
  Index robot = 0;          ///< the benchmark's robot index
  Index thread = 0;         ///< the thread that stepped it (the one whose controller acted)
  Index column = 0;         ///< its column in that controller's batch
  Index step = 0;           ///< policy steps into the episode (1: after the first)
  double time = 0;          ///< episode time (s)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< base, world (m)
  double progress = 0;      ///< forward progress (m)
};
/// Called after every policy step of every robot still walking, from the benchmark's threads
/// (concurrently: keep per-thread state, `BenchmarkStep::thread`).
using BenchmarkObserver = std::function<void(const BenchmarkStep&)>;

/// The segment of a course under world x, from the segments' starts (0 before the second's).
inline Index course_segment_at(const std::vector<double>& segment_x, double x) noexcept {
  Index k = 0;
  for (std::size_t i = 1; i < segment_x.size(); ++i)
    if (x >= segment_x[i]) k = static_cast<Index>(i);
  return k;
}

/// A mixed course and where its segments start.
struct CourseRun {
  TerrainResult result;            ///< named "course"; BenchmarkConfig::terrains is not used
  std::vector<double> segment_x;   ///< each segment's start along x (m)
  /// The segment under world x (0 before the second's start).
  Index segment_at(double x) const noexcept { return course_segment_at(segment_x, x); }
};

/// How two runs of the same benchmark agree, terrain by terrain and robot by robot.
struct BenchmarkAgreement {
  TerrainType terrain = TerrainType::Flat;
  Index robots = 0;
  Index same_outcome = 0;         ///< both succeeded or both failed
  Index both_succeeded = 0, only_first = 0, only_second = 0;
  double mean_progress_first = 0, mean_progress_second = 0;
  double mean_abs_progress_difference = 0;  ///< mean over robots of |progress_1 - progress_2| (m)
};

/// Robot-by-robot agreement of two reports over the same config (errors: different terrains
/// or robot counts).
inline Result<std::vector<BenchmarkAgreement>> compare_benchmarks(const BenchmarkReport& a, const BenchmarkReport& b) {
  if (a.terrains.size() != b.terrains.size())
    return make_error(ErrorCode::InvalidArgument, "terrains", std::to_string(a.terrains.size()), std::to_string(b.terrains.size()));
  std::vector<BenchmarkAgreement> out;
  for (std::size_t t = 0; t < a.terrains.size(); ++t) {
    const TerrainResult &x = a.terrains[t], &y = b.terrains[t];
    if (x.terrain != y.terrain || x.episodes.size() != y.episodes.size() || x.episodes.empty())
      return make_error(ErrorCode::InvalidArgument, "terrains[" + std::to_string(t) + "]", "the same terrain and robots",
                        std::string(to_string(x.terrain)) + " x " + std::to_string(x.episodes.size()) + " against " +
                            to_string(y.terrain) + " x " + std::to_string(y.episodes.size()));
    BenchmarkAgreement g;
    g.terrain = x.terrain;
    g.robots = static_cast<Index>(x.episodes.size());
    for (std::size_t r = 0; r < x.episodes.size(); ++r) {
      const EpisodeRecord &e = x.episodes[r], &f = y.episodes[r];
      g.same_outcome += e.success == f.success ? 1 : 0;
      g.both_succeeded += e.success && f.success ? 1 : 0;
      g.only_first += e.success && !f.success ? 1 : 0;
      g.only_second += !e.success && f.success ? 1 : 0;
      g.mean_progress_first += e.progress;
      g.mean_progress_second += f.progress;
      g.mean_abs_progress_difference += std::abs(e.progress - f.progress);
    }
    const double n = static_cast<double>(g.robots);
    g.mean_progress_first /= n;
    g.mean_progress_second /= n;
    g.mean_abs_progress_difference /= n;
    out.push_back(g);
  }
  return out;
}

}  // namespace cmoe
