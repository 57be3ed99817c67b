// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A benchmark report (sim/benchmark.hpp) as JSON and as the paper-style text table:
///
///   {"config": {"difficulty": 0.5, "robots": 500, "speed": 0.8, "seconds": 20, ...},
///    "terrains": [{"terrain": "stairs_up", "robots": 500, "successes": 412,
///                  "success_rate": 0.824, "success_ci95": [0.788, 0.855],
///                  "mean_distance": 14.2, "distance_std": 3.1, "mean_speed": 0.71,
///                  "mean_footfalls": 48.5, "mean_slid": 0.4,
///                  "ends": {"illegal_contact": 50, "tilt": 38, ...}, "left_runway": 0,
///                  "episodes": {"success": [...], "progress": [...], "seconds": [...],
///                               "end": [...], "left_runway": [...], "footfalls": [...],
///                               "slid": [...]}}, ...]}
///
/// ("episodes": every robot's, in robot order, as columns; robot r walked runway variant
/// r mod runway_variants. A handover's report, run_benchmark_handover, adds "handover_tilt":
/// each robot's tilt when the expert or the gait took over, -1 for one that had ended before.)

#include "cmoe/io/document.hpp"
#include "cmoe/sim/benchmark_report.hpp"

#include <cstdio>  // snprintf
#include <string>  // string

namespace cmoe::io {

inline Json benchmark_config_json(const BenchmarkConfig& c) {
  Json t = Json::array();
  for (TerrainType x : c.terrains) t.push_back(cmoe::to_string(x));
  return Json{{"terrains", t},
              {"difficulty", c.difficulty},
              {"robots", c.robots},
              {"runway_variants", c.runway_variants},
              {"speed", c.speed},
              {"seconds", c.seconds},
              {"spawn_x", c.spawn_x},
              {"spawn_spread_y", c.spawn_spread_y},
              {"observation_noise", c.observation_noise},
              {"height_noise", c.height_noise},
              {"randomization", c.randomization},
              {"leaving_runway_fails", c.leaving_runway_fails},
              {"tilt_limit", c.tilt_limit},
              {"success_progress", c.success_progress},
              {"action_delay_max", c.action_delay_max},
              {"seed", c.seed}};
}

inline Json benchmark_report_json(const BenchmarkReport& r) {
  Json terrains = Json::array();
  for (const TerrainResult& t : r.terrains) {
    Json ends = Json::object();
    for (int e = 1; e < 5; ++e) ends[cmoe::to_string(static_cast<EpisodeEnd>(e))] = t.ends[static_cast<std::size_t>(e)];
    Json success = Json::array(), progress = Json::array(), seconds = Json::array(), end = Json::array(), left = Json::array(),
         footfalls = Json::array(), slid = Json::array(), tilt = Json::array();
    bool handover = false;
    for (const EpisodeRecord& e : t.episodes) {
      tilt.push_back(e.handover_tilt);
      handover = handover || e.handover_tilt >= 0;
      success.push_back(e.success);
      progress.push_back(e.progress);
      seconds.push_back(e.seconds);
      end.push_back(cmoe::to_string(e.end));
      left.push_back(e.left_runway);
      footfalls.push_back(e.footfalls);
      slid.push_back(e.slid);
    }
    Json episodes{{"success", success}, {"progress", progress}, {"seconds", seconds}, {"end", end},
                  {"left_runway", left}, {"footfalls", footfalls}, {"slid", slid}};
    if (handover) episodes["handover_tilt"] = tilt;  // (a handover's: -1 for a robot that had ended before it)
    terrains.push_back(Json{{"terrain", t.name.empty() ? std::string(cmoe::to_string(t.terrain)) : t.name},
                            {"robots", t.robots},
                            {"successes", t.successes},
                            {"success_rate", t.success_rate},
                            {"success_ci95", {t.success_ci.low, t.success_ci.high}},
                            {"mean_distance", t.mean_distance},
                            {"distance_std", t.distance_std},
                            {"mean_speed", t.mean_speed},
                            {"mean_footfalls", t.mean_footfalls},
                            {"mean_slid", t.mean_slid},
                            {"ends", ends},
                            {"left_runway", t.left_runway},
                            {"episodes", episodes}});
  }
  return Json{{"config", benchmark_config_json(r.config)}, {"terrains", terrains}};
}

/// The paper-style table: terrain, success rate [95 % interval], mean distance, mean speed,
/// then how the robots got there (footfalls and the distance their feet slid, per robot) and
/// how their episodes ended.
inline std::string benchmark_table(const BenchmarkReport& r) {
  std::string s;
  char line[256];
  std::snprintf(line, sizeof line, "%-12s %8s %17s %10s %9s %5s %7s %s\n", "terrain", "SR", "95% CI", "distance", "speed",
                "steps", "slid", "ends (illegal/tilt/gap/time)");
  s += line;
  for (const TerrainResult& t : r.terrains) {
    std::snprintf(line, sizeof line, "%-12s %8.3f   [%.3f, %.3f] %8.2f m %6.2f m/s %5.1f %5.2f m %ld/%ld/%ld/%ld\n",
                  (t.name.empty() ? std::string(cmoe::to_string(t.terrain)) : t.name).c_str(), t.success_rate,
                  t.success_ci.low, t.success_ci.high, t.mean_distance, t.mean_speed, t.mean_footfalls, t.mean_slid,
                  static_cast<long>(t.ends[1]), static_cast<long>(t.ends[2]), static_cast<long>(t.ends[3]),
                  static_cast<long>(t.ends[4]));
    s += line;
  }
  return s;
}

}  // namespace cmoe::io
