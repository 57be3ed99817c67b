// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What the benchmark-running tools (cmoe_benchmark, cmoe_analyze) parse alike: terrain lists,
// the benchmark's options, a model file the harness can run.

#include "cmoe/io/deploy_formats.hpp"
#include "cmoe/sim/benchmark.hpp"
#include "tool_args.hpp"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace cmoe_tools {

inline bool parse_terrain(const std::string& s, cmoe::TerrainType& out) {
  for (int i = 0; i <= static_cast<int>(cmoe::TerrainType::Mix2); ++i) {
    const auto t = static_cast<cmoe::TerrainType>(i);
    if (s == cmoe::to_string(t)) {
      out = t;
      return true;
    }
  }
  return false;
}

/// "a,b,c" into terrains; false (with a message on stderr) on an unknown name.
inline bool parse_terrain_list(const std::string& list, std::vector<cmoe::TerrainType>& out) {
  out.clear();
  std::size_t at = 0;
  while (at <= list.size()) {
    const std::size_t comma = list.find(',', at);
    const std::string name = list.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    cmoe::TerrainType t;
    if (!parse_terrain(name, t)) {
      std::fprintf(stderr, "--terrains: unknown terrain '%s'\n", name.c_str());
      return false;
    }
    out.push_back(t);
    if (comma == std::string::npos) break;
    at = comma + 1;
  }
  return true;
}

/// The benchmark's common options at argv[i] (advancing i past a value): true when taken.
/// `bad` is set when the option is known but its value is not a number (or, for
/// --action-delay, not a whole one).
inline bool parse_benchmark_option(int argc, char** argv, int& i, cmoe::BenchmarkConfig& c, bool& bad) {
  const std::string a = argv[i];
  auto value = [&](double& out) {
    if (i + 1 >= argc || !parse_number(argv[i + 1], out)) {
      bad = true;
      return false;
    }
    ++i;
    return true;
  };
  double v = 0;
  if (a == "--robots") { if (value(v)) c.robots = static_cast<cmoe::Index>(v); }
  else if (a == "--difficulty") { if (value(v)) c.difficulty = v; }
  else if (a == "--seconds") { if (value(v)) c.seconds = v; }
  else if (a == "--speed") { if (value(v)) c.speed = v; }
  else if (a == "--variants") { if (value(v)) c.runway_variants = static_cast<cmoe::Index>(v); }
  else if (a == "--threads") { if (value(v)) c.threads = static_cast<cmoe::Index>(v); }
  else if (a == "--seed") { if (value(v)) c.seed = static_cast<std::uint64_t>(v); }
  else if (a == "--tilt-limit") { if (value(v)) c.tilt_limit = v; }
  else if (a == "--action-delay") {  // (its range is validate()'s)
    if (value(v) && !(v == std::floor(v) && std::abs(v) <= 1e6)) {
      std::fprintf(stderr, "--action-delay: a whole number of physics steps, not %s\n", argv[i]);
      bad = true;
    } else if (!bad) {
      c.action_delay_max = static_cast<cmoe::Index>(v);
    }
  }
  else if (a == "--no-noise") c.observation_noise = c.height_noise = false;
  else if (a == "--randomization") c.randomization = true;
  else if (a == "--terrains") {
    if (i + 1 >= argc || !parse_terrain_list(argv[i + 1], c.terrains)) bad = true;
    else ++i;
  } else {
    return false;
  }
  return true;
}

/// A model file (an actor-critic or a policy file) the harness can run: 527 actor
/// observations, 12 actions. False with a message on stderr.
inline bool load_harness_model(const std::string& path, cmoe::ActorCritic<float>& out) {
  auto loaded = cmoe::io::load_network(path);
  if (!loaded) {
    std::fprintf(stderr, "%s\n", loaded.error().message().c_str());
    return false;
  }
  out = std::move(loaded).value();
  if (out.layout().actor_size != 527 || out.config.observation.n_actions != 12) {
    std::fprintf(stderr, "%s: the harness needs 527 actor observations and 12 actions, the model has %ld and %ld\n", path.c_str(),
                 static_cast<long>(out.layout().actor_size), static_cast<long>(out.config.observation.n_actions));
    return false;
  }
  return true;
}

}  // namespace cmoe_tools
