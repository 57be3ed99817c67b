// SPDX-License-Identifier: BSD-3-Clause
// Throughput of the MuJoCo adapter next to the kinematic harness's, in the same run on the same
// curriculum grid and task: environment steps per second of the vectorised environment on each
// (1 thread; one environment step = 4 physics steps of 5 ms, observations with the height-map
// noise, rewards, terminations, auto-reset), and of the physics alone. MuJoCo steps its model
// `substeps` times per physics step (0.001 s x 5 by default).
//
//   bench_mujoco [--envs N] [--steps S] [--substeps K] [--json FILE]

#include "common/timing.hpp"
#include "cmoe/sim.hpp"
#include "cmoe/sim/mujoco_adapter.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

namespace {
template <class Env>
double run_env(Env& env, cmoe::Index envs, cmoe::Index steps, cmoe::bench::LatencyStats& st) {
  cmoe::Rng rng(1);
  cmoe::EnvBuffers<float> b;
  env.reset(rng, b);
  cmoe::Matrix<float> a(12, envs);
  cmoe::Rng arng(2);
  std::vector<double> ns;
  for (cmoe::Index s = 0; s < steps; ++s) {
    for (cmoe::Index k = 0; k < a.size(); ++k) a.data()[k] = static_cast<float>(arng.uniform(-0.5, 0.5));
    const auto t0 = cmoe::bench::now_ns();
    env.step(a, rng, b);
    ns.push_back(static_cast<double>(cmoe::bench::now_ns() - t0));
  }
  double total = 0;
  for (double v : ns) total += v;
  st = cmoe::bench::summarize(ns);
  return static_cast<double>(envs * steps) / (total * 1e-9);
}
}  // namespace

int main(int argc, char** argv) {
  cmoe::Index envs = 32, steps = 100, substeps = 5;
  std::string json;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--envs" && i + 1 < argc) envs = std::atol(argv[++i]);
    else if (a == "--steps" && i + 1 < argc) steps = std::atol(argv[++i]);
    else if (a == "--substeps" && i + 1 < argc) substeps = std::atol(argv[++i]);
    else if (a == "--json" && i + 1 < argc) json = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_mujoco [--envs N] [--steps S] [--substeps K] [--json FILE]\n");
      return 2;
    }
  }
  if (envs < 1 || steps < 1 || substeps < 1) {
    std::fprintf(stderr, "bench_mujoco: --envs, --steps and --substeps must be positive\n");
    return 2;
  }
  cmoe::SimVecEnvConfig c;
  c.n_envs = envs;
  c.threads = 1;
  cmoe::MujocoAdapterConfig mc;
  mc.substeps = substeps;
  mc.model.timestep = 0.005 / static_cast<double>(substeps);
  std::printf("%d environments, %d steps, MuJoCo %d (header %d), %d x %.4f s per physics step\n", static_cast<int>(envs),
              static_cast<int>(steps), mj_version(), mjVERSION_HEADER, static_cast<int>(substeps), mc.model.timestep);
  std::printf("%-36s %14s %10s %10s %10s\n", "what", "env-steps/s", "median ms", "p99 ms", "max ms");
  std::string out = "{\"envs\": " + std::to_string(envs) + ", \"substeps\": " + std::to_string(substeps) + ", \"results\": [";
  double rates[2] = {0, 0};
  {
    auto env = cmoe::make_harness_vec_env<float>(c);
    if (!env) {
      std::fprintf(stderr, "%s\n", env.error().message().c_str());
      return 1;
    }
    cmoe::bench::LatencyStats st;
    rates[0] = run_env(*env.value(), envs, steps, st);
    std::printf("%-36s %14.0f %10.2f %10.2f %10.2f\n", "vec env on the kinematic harness", rates[0], st.median_us / 1000,
                st.p99_us / 1000, st.max_us / 1000);
    out += "{\"what\": \"harness_vec_env\", \"env_steps_per_s\": " + std::to_string(rates[0]) + "}";
  }
  {
    auto env = cmoe::make_mujoco_vec_env<float>(c, mc);
    if (!env) {
      std::fprintf(stderr, "%s\n", env.error().message().c_str());
      return 1;
    }
    cmoe::bench::LatencyStats st;
    rates[1] = run_env(*env.value(), envs, steps, st);
    cmoe::Index diverged = 0;
    for (cmoe::Index e = 0; e < envs; ++e) diverged += env.value()->adapter(e).divergences();
    std::printf("%-36s %14.0f %10.2f %10.2f %10.2f   (%ld steps undone)\n", "vec env on MuJoCo", rates[1], st.median_us / 1000,
                st.p99_us / 1000, st.max_us / 1000, static_cast<long>(diverged));
    out += ", {\"what\": \"mujoco_vec_env\", \"env_steps_per_s\": " + std::to_string(rates[1]) + "}";
  }
  // the physics alone, one robot holding a moving pose on the grid's start platform
  {
    cmoe::SimVecEnvConfig one = c;
    one.n_envs = 1;
    auto env = cmoe::make_mujoco_vec_env<float>(one, mc);
    if (!env) return 1;
    cmoe::MujocoAdapter a = std::move(cmoe::MujocoAdapter::create(env.value()->adapter(0).shared_model().terrain(), mc)).value();
    const cmoe::RobotDescription r = cmoe::g1_description();
    cmoe::JointCommand cmd = cmoe::JointCommand::zeros(12);
    for (int i = 0; i < 12; ++i) {
      cmd.kp(i) = r.joints[static_cast<std::size_t>(i)].kp;
      cmd.kd(i) = r.joints[static_cast<std::size_t>(i)].kd;
    }
    cmoe::ResetSpec rs;
    rs.x = 1.0;
    rs.y = 1.0;
    a.reset(rs);
    const cmoe::Index n = envs * steps;
    const auto t0 = cmoe::bench::now_ns();
    for (cmoe::Index s = 0; s < n; ++s) {
      for (int i = 0; i < 12; ++i)
        cmd.q(i) = r.joints[static_cast<std::size_t>(i)].default_position + 0.05 * std::sin(0.01 * static_cast<double>(s) + i);
      a.set_joint_command(cmd);
      for (int k = 0; k < 4; ++k) a.step();
      if (s % 50 == 0) a.reset(rs);  // (before the unbalanced pose has fallen)
    }
    const double rate = static_cast<double>(n) / (static_cast<double>(cmoe::bench::now_ns() - t0) * 1e-9);
    std::printf("%-36s %14.0f\n", "MuJoCo physics alone (4 x 5 ms)", rate);
    out += ", {\"what\": \"mujoco_physics\", \"env_steps_per_s\": " + std::to_string(rate) + "}";
  }
  std::printf("harness / MuJoCo (vec env): %.1fx\n", rates[0] / rates[1]);
  out += "], \"harness_over_mujoco\": " + std::to_string(rates[0] / rates[1]) + "}\n";
  if (!json.empty()) std::ofstream(json) << out;
  return 0;
}
