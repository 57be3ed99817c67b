// SPDX-License-Identifier: BSD-3-Clause
// Learning curves of PPO on ContextReach (include/cmoe/rl/context_reach.hpp) for Base, Vanilla
// MoE and CMoE with the default PpoConfig: mean reward per step of every iteration, averaged over
// seeds, and, for the mixtures, how the trained gate splits the task's contexts between experts
// (the mean gate weight per context, and the mutual information between the context and the
// expert of largest weight, in bits; log2(4) = 2 bits is a one-to-one split).
//
//     bench_ppo_learning [--iterations N] [--envs N] [--seeds K] [--json FILE]
//
// The test suite runs a 40-iteration CMoE version of this (tests/rl/runner.cpp).
#include "common/timing.hpp"

#include <cmoe/policy.hpp>
#include <cmoe/rl.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

using namespace cmoe;

namespace {

struct Curve {
  std::vector<double> reward;  // per iteration, mean over seeds
  double seconds = 0;
  std::vector<std::vector<double>> context_gate;  // [context][expert], last seed
  double mutual_information_bits = 0;             // mean over seeds
};

// Mean gate weight per context and I(context; argmax expert) of a trained model.
void gate_by_context(const ActorCritic<float>& m, const ContextReachConfig& base, Rng& rng,
                     std::vector<std::vector<double>>& table, double& mi_bits) {
  ContextReachConfig c = base;
  c.n_envs = 1024;
  ContextReach<float> env(c);
  EnvBuffers<float> b = make_env_buffers<float>(env.spec());
  env.reset(rng, b);
  auto ws = make_workspace(m, c.n_envs, WorkspaceKind::Inference);
  act(m, ws, b.actor_obs);
  const auto w = gate_weights(ws);
  const Index K = c.n_contexts, E = m.n_experts();
  table.assign(static_cast<std::size_t>(K), std::vector<double>(static_cast<std::size_t>(E), 0.0));
  std::vector<double> count(static_cast<std::size_t>(K), 0.0);
  std::vector<std::vector<double>> joint(static_cast<std::size_t>(K),
                                         std::vector<double>(static_cast<std::size_t>(E), 0.0));
  for (Index e = 0; e < c.n_envs; ++e) {
    const auto k = static_cast<std::size_t>(env.context(e));
    Index best = 0;
    for (Index i = 0; i < E; ++i) {
      table[k][static_cast<std::size_t>(i)] += w(i, e);
      if (w(i, e) > w(best, e)) best = i;
    }
    joint[k][static_cast<std::size_t>(best)] += 1.0;
    count[k] += 1.0;
  }
  for (std::size_t k = 0; k < table.size(); ++k)
    for (double& v : table[k]) v /= std::max(count[k], 1.0);
  const double n = static_cast<double>(c.n_envs);
  std::vector<double> pe(static_cast<std::size_t>(E), 0.0);
  for (const auto& row : joint)
    for (std::size_t i = 0; i < row.size(); ++i) pe[i] += row[i] / n;
  mi_bits = 0.0;
  for (std::size_t k = 0; k < joint.size(); ++k)
    for (std::size_t i = 0; i < joint[k].size(); ++i) {
      const double p = joint[k][i] / n;
      if (p > 0) mi_bits += p * std::log2(p / ((count[k] / n) * pe[i]));
    }
}

}  // namespace

int main(int argc, char** argv) {
  int iterations = 150, seeds = 3;
  Index n_envs = 64;
  std::string json_path;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--iterations") && i + 1 < argc)
      iterations = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--envs") && i + 1 < argc)
      n_envs = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--seeds") && i + 1 < argc)
      seeds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--json") && i + 1 < argc)
      json_path = argv[++i];
  }
  if (iterations < 1 || seeds < 1 || n_envs < 1) {
    std::fprintf(stderr, "bench_ppo_learning: bad arguments\n");
    return 2;
  }
  std::printf("cpu: %s\ncompiler: %s\nContextReach, %ld envs x 24 steps per iteration, %d "
              "iterations, %d seed(s), default PpoConfig\n\n",
              bench::cpu_name().c_str(), bench::compiler_name().c_str(), static_cast<long>(n_envs),
              iterations, seeds);
  ContextReachConfig ec;
  ec.n_envs = n_envs;
  const PolicyVariant variants[] = {PolicyVariant::Base, PolicyVariant::VanillaMoE, PolicyVariant::CMoE};
  std::vector<Curve> curves;
  for (PolicyVariant v : variants) {
    Curve cv;
    cv.reward.assign(static_cast<std::size_t>(iterations), 0.0);
    const auto t0 = bench::now_ns();
    for (int seed = 1; seed <= seeds; ++seed) {
      Rng rng(static_cast<std::uint64_t>(seed));
      ContextReach<float> env(ec);
      ActorCritic<float> model = make_actor_critic<float>(context_reach_policy(v, ec), rng);
      OnPolicyRunner<float> runner(model, env, official_ppo_config());
      for (int it = 0; it < iterations; ++it)
        cv.reward[static_cast<std::size_t>(it)] += runner.iterate(rng).mean_reward / seeds;
      if (v != PolicyVariant::Base) {
        double mi = 0;
        gate_by_context(model, ec, rng, cv.context_gate, mi);
        cv.mutual_information_bits += mi / seeds;
      }
    }
    cv.seconds = static_cast<double>(bench::now_ns() - t0) * 1e-9;
    curves.push_back(cv);
  }
  auto window = [](const std::vector<double>& r, int from, int to) {
    double s = 0;
    for (int i = from; i < to; ++i) s += r[static_cast<std::size_t>(i)];
    return s / std::max(1, to - from);
  };
  std::printf("| %-12s | %9s | %9s | %9s | %9s | %12s | %9s |\n", "mean reward", "iter 1",
              "iter 25", "iter 50", "last 10", "I(ctx;exp)", "seconds");
  std::printf("|--------------|-----------|-----------|-----------|-----------|--------------|-----------|\n");
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < curves.size(); ++i) {
    const Curve& c = curves[i];
    const int n = iterations;
    auto at = [&](int k) { return c.reward[static_cast<std::size_t>(std::min(k, n) - 1)]; };
    std::printf("| %-12s | %9.3f | %9.3f | %9.3f | %9.3f | %12s | %9.1f |\n", to_string(variants[i]),
                at(1), at(25), at(50), window(c.reward, std::max(0, n - 10), n),
                variants[i] == PolicyVariant::Base
                    ? "-"
                    : (std::to_string(c.mutual_information_bits).substr(0, 5) + " bits").c_str(),
                c.seconds);
    out.push_back({{"variant", to_string(variants[i])},
                   {"reward", c.reward},
                   {"seconds", c.seconds},
                   {"context_gate", c.context_gate},
                   {"mutual_information_bits", c.mutual_information_bits}});
  }
  for (std::size_t i = 0; i < curves.size(); ++i) {
    if (curves[i].context_gate.empty()) continue;
    std::printf("\n%s: mean gate weight per context (rows) and expert (columns), last seed\n",
                to_string(variants[i]));
    for (std::size_t k = 0; k < curves[i].context_gate.size(); ++k) {
      std::printf("  context %zu:", k);
      for (double w : curves[i].context_gate[k]) std::printf(" %5.2f", w);
      std::printf("\n");
    }
  }
  if (!json_path.empty())
    std::ofstream(json_path) << nlohmann::json{{"cpu", bench::cpu_name()},
                                               {"n_envs", n_envs},
                                               {"iterations", iterations},
                                               {"seeds", seeds},
                                               {"results", out}}
                                    .dump(2)
                             << "\n";
  return 0;
}
