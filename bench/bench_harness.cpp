// SPDX-License-Identifier: BSD-3-Clause
// Throughput of the kinematic harness: environment steps per second of the whole vectorised
// environment (4 physics steps, observations with the height-map noise, rewards, terminations,
// auto-reset) and of the harness's physics alone, on 1 and 2 threads; per-step time of the
// vectorised step as median / p99 / max.
//
//   bench_harness [--envs N] [--steps S] [--json FILE]

#include "common/timing.hpp"

#include "cmoe/sim.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  cmoe::Index envs = 512, steps = 300;
  std::string json;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--envs" && i + 1 < argc) envs = std::atol(argv[++i]);
    else if (a == "--steps" && i + 1 < argc) steps = std::atol(argv[++i]);
    else if (a == "--json" && i + 1 < argc) json = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_harness [--envs N] [--steps S] [--json FILE]\n");
      return 2;
    }
  }
  std::string out = "{\"envs\": " + std::to_string(envs) + ", \"results\": [";
  std::printf("%-32s %8s %14s %10s %10s %10s\n", "what", "threads", "env-steps/s", "median ms", "p99 ms", "max ms");
  bool first = true;
  for (cmoe::Index threads : {cmoe::Index(1), cmoe::Index(2)}) {
    cmoe::SimVecEnvConfig c;
    c.n_envs = envs;
    c.threads = threads;
    auto env = cmoe::make_harness_vec_env<float>(c);
    if (!env) {
      std::fprintf(stderr, "%s\n", env.error().message().c_str());
      return 1;
    }
    cmoe::Rng rng(1);
    cmoe::EnvBuffers<float> b;
    env.value()->reset(rng, b);
    cmoe::Matrix<float> a(12, envs);
    cmoe::Rng arng(2);
    std::vector<double> ns;
    for (cmoe::Index s = 0; s < steps; ++s) {
      for (cmoe::Index k = 0; k < a.size(); ++k) a.data()[k] = static_cast<float>(arng.uniform(-0.5, 0.5));
      const auto t0 = cmoe::bench::now_ns();
      env.value()->step(a, rng, b);
      ns.push_back(static_cast<double>(cmoe::bench::now_ns() - t0));
    }
    double total = 0;
    for (double v : ns) total += v;
    const double rate = static_cast<double>(envs * steps) / (total * 1e-9);
    const cmoe::bench::LatencyStats st = cmoe::bench::summarize(ns);
    std::printf("%-32s %8ld %14.0f %10.2f %10.2f %10.2f\n", "vec env (task + physics)", static_cast<long>(threads), rate,
                st.median_us / 1000, st.p99_us / 1000, st.max_us / 1000);
    out += std::string(first ? "" : ", ") + "{\"what\": \"vec_env\", \"threads\": " + std::to_string(threads) +
           ", \"env_steps_per_s\": " + std::to_string(rate) + ", \"median_ms\": " + std::to_string(st.median_us / 1000) +
           ", \"p99_ms\": " + std::to_string(st.p99_us / 1000) + ", \"max_ms\": " + std::to_string(st.max_us / 1000) + "}";
    first = false;
  }
  // the physics alone: one harness, PD on a moving target, 4 physics steps per env step
  {
    cmoe::KinematicHarness h;
    cmoe::JointCommand cmd = cmoe::JointCommand::zeros(12);
    const cmoe::RobotDescription r = cmoe::g1_description();
    for (int i = 0; i < 12; ++i) {
      cmd.kp(i) = r.joints[static_cast<std::size_t>(i)].kp;
      cmd.kd(i) = r.joints[static_cast<std::size_t>(i)].kd;
    }
    const cmoe::Index n = envs * steps / 4;
    const auto t0 = cmoe::bench::now_ns();
    for (cmoe::Index s = 0; s < n; ++s) {
      for (int i = 0; i < 12; ++i)
        cmd.q(i) = r.joints[static_cast<std::size_t>(i)].default_position + 0.05 * std::sin(0.01 * static_cast<double>(s) + i);
      h.set_joint_command(cmd);
      for (int k = 0; k < 4; ++k) h.step();
      if (s % 500 == 0) h.reset(cmoe::ResetSpec{});
    }
    const double secs = static_cast<double>(cmoe::bench::now_ns() - t0) * 1e-9;
    const double rate = static_cast<double>(n) / secs;
    std::printf("%-32s %8d %14.0f\n", "harness physics (4 x 5 ms)", 1, rate);
    out += ", {\"what\": \"physics\", \"threads\": 1, \"env_steps_per_s\": " + std::to_string(rate) + "}";
  }
  out += "]}\n";
  if (!json.empty()) std::ofstream(json) << out;
  return 0;
}
