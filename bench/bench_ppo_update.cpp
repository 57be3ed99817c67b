// SPDX-License-Identifier: BSD-3-Clause
// PPO update throughput of the official-size networks: one epoch of 4 minibatches over
// N environments x 24 steps of synthetic rollout data, each minibatch the whole CMoE update
// (act, KL-adaptive learning rate, both estimators' steps, the contrastive loss, backward,
// clipping, Adam). Next to the same update in PyTorch (bench/torch_ppo_update.py, the authors'
// order on the twin networks) with the same number of threads, in the same invocation.
//
//     bench_ppo_update [--envs N] [--reps R] [--variant cmoe|vanilla_moe|base] [--threads K]
//                      [--no-torch] [--json FILE]
//
// Built twice: bench_ppo_update (Eigen's own GEMM) and, when OpenBLAS is found,
// bench_ppo_update_blas (EIGEN_USE_BLAS: Eigen's matrix products call OpenBLAS's sgemm).
#include "common/timing.hpp"

#include <cmoe/policy.hpp>
#include <cmoe/rl.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#if defined(_OPENMP)
#include <omp.h>
#endif

#if defined(EIGEN_USE_BLAS)
extern "C" void openblas_set_num_threads(int);  // OpenBLAS's own API
#endif

using namespace cmoe;

namespace {

#if defined(EIGEN_USE_BLAS)
constexpr const char* kGemm = "OpenBLAS (EIGEN_USE_BLAS)";
#else
constexpr const char* kGemm = "Eigen";
#endif

nlohmann::json run_peer(const std::string& cmd) {
  nlohmann::json peer;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    std::string out;
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    if (pclose(p) == 0) peer = nlohmann::json::parse(out, nullptr, false);
  }
  if (peer.is_discarded() || !peer.is_object()) return nlohmann::json();
  return peer;
}

}  // namespace

int main(int argc, char** argv) {
  Index n_envs = 1024;
  int reps = 3, threads = 1;
  bool torch = true;
  std::string json_path, variant_name = "cmoe";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--envs") && i + 1 < argc)
      n_envs = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--reps") && i + 1 < argc)
      reps = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--variant") && i + 1 < argc)
      variant_name = argv[++i];
    else if (!std::strcmp(argv[i], "--json") && i + 1 < argc)
      json_path = argv[++i];
    else if (!std::strcmp(argv[i], "--no-torch"))
      torch = false;
  }
  PolicyVariant variant;
  if (!policy_variant_from_string(variant_name, variant) || n_envs < 1 || reps < 1 || threads < 1) {
    std::fprintf(stderr, "bench_ppo_update: bad arguments\n");
    return 2;
  }
#if defined(EIGEN_USE_BLAS)
  openblas_set_num_threads(threads);  // the environment is read when the library loads
#elif defined(_OPENMP)
  Eigen::setNbThreads(threads);
#else
  if (threads != 1) {
    std::fprintf(stderr, "bench_ppo_update: built without OpenMP, running on 1 thread\n");
    threads = 1;
  }
#endif
  const ActorCriticConfig mc = official_config(variant);
  Rng rng(1);
  ActorCritic<float> model = make_actor_critic<float>(mc, rng);
  const ObservationLayout L = model.layout();
  PpoConfig pc = official_ppo_config();
  pc.n_epochs = 1;
  const EnvSpec spec{n_envs, L.actor_size, L.critic_size, model.n_actions()};
  RolloutStorage<float> st = make_rollout_storage<float>(spec, pc.n_steps);
  fill_normal(rng, st.actor_obs);
  fill_normal(rng, st.critic_obs);
  fill_normal(rng, st.next_critic_obs);
  fill_normal(rng, st.action_mean);
  st.action_mean *= 0.1f;
  st.action_std.setOnes();
  fill_normal(rng, st.actions);
  st.actions += st.action_mean;
  for (Index j = 0; j < st.size(); ++j)
    st.log_probs(0, j) =
        static_cast<float>(-0.5 * (st.actions.col(j) - st.action_mean.col(j)).squaredNorm() -
                           12 * 0.9189385332046727);
  fill_normal(rng, st.values);
  fill_normal(rng, st.returns);
  fill_normal(rng, st.advantages);
  st.step = st.n_steps;

  CmoePpo<float> ppo(model, pc, st.size());
  std::printf("cpu: %s\ncompiler: %s\nEigen SIMD: %s\nGEMM: %s, %d thread(s)\n", bench::cpu_name().c_str(),
              bench::compiler_name().c_str(), bench::simd_in_use().c_str(), kGemm, threads);
  std::printf("network: official %s, %ld parameters; %ld envs x %ld steps = %ld samples, "
              "minibatch %ld\n\n",
              to_string(variant), static_cast<long>(parameter_count(model)), static_cast<long>(n_envs),
              static_cast<long>(pc.n_steps), static_cast<long>(st.size()),
              static_cast<long>(ppo.minibatch_size()));
  ppo.update(model, st, rng);  // warm-up (first touch of every buffer)
  std::vector<double> ns;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = bench::now_ns();
    const PpoUpdateStats s = ppo.update(model, st, rng);
    ns.push_back(static_cast<double>(bench::now_ns() - t0));
    if (!s.status.ok()) std::printf("warning: %s\n", s.status.error().message().c_str());
  }
  const bench::LatencyStats s = bench::summarize(ns);
  const double samples = static_cast<double>(st.size());
  const double cmoe_sps = samples / (s.median_us * 1e-6);

  // PyTorch splits k cores between its intra-op threads and OpenBLAS's own; every split is
  // tried and the fastest kept, so the peer runs at its best on the same cores
  nlohmann::json peer;
  if (torch) {
    std::vector<std::pair<int, int>> splits = {{threads, threads}};
    if (threads > 1) splits.insert(splits.end(), {{1, threads}, {threads, 1}});
    for (const auto& [torch_threads, blas_threads] : splits) {
      const std::string cmd = "OPENBLAS_NUM_THREADS=" + std::to_string(blas_threads) +
                              " OMP_NUM_THREADS=" + std::to_string(torch_threads) +
                              " /usr/bin/python3 " + CMOE_BENCH_DIR + "/torch_ppo_update.py " +
                              std::to_string(torch_threads) + " " + std::to_string(n_envs) + " " +
                              std::to_string(reps) + " " + variant_name + " 2>/dev/null";
      nlohmann::json p = run_peer(cmd);
      if (!p.is_object()) continue;
      p["openblas_threads"] = blas_threads;
      std::printf("PyTorch peer: %d intra-op thread(s), OpenBLAS %d thread(s): %.0f samples/s\n",
                  torch_threads, blas_threads, p["samples_per_s"].get<double>());
      if (!peer.is_object() || p["samples_per_s"].get<double>() > peer["samples_per_s"].get<double>())
        peer = p;
    }
    if (!peer.is_object())
      std::printf("PyTorch peer unavailable (needs /usr/bin/python3 with torch); cmoe only\n");
    std::printf("\n");
  }
  std::printf("| %-34s | %10s | %10s | %10s | %12s |\n", "one update (1 epoch x 4 minibatches)",
              "median s", "p99 s", "max s", "samples/s");
  std::printf("|------------------------------------|------------|------------|------------|--------------|\n");
  std::printf("| %-34s | %10.3f | %10.3f | %10.3f | %12.0f |\n", (std::string("cmoe, ") + kGemm).c_str(),
              s.median_us * 1e-6, s.p99_us * 1e-6, s.max_us * 1e-6, cmoe_sps);
  double ratio = 0;
  if (peer.is_object()) {
    std::printf("| %-34s | %10.3f | %10.3f | %10.3f | %12.0f |\n", "PyTorch (authors' update, twin)",
                peer["median_s"].get<double>(), peer["p99_s"].get<double>(), peer["max_s"].get<double>(),
                peer["samples_per_s"].get<double>());
    ratio = cmoe_sps / peer["samples_per_s"].get<double>();
    std::printf("\nthroughput ratio cmoe / PyTorch: %.2fx (%s, %d core(s): its fastest split, "
                "%d intra-op x OpenBLAS %d; same data sizes)\n",
                ratio, peer["peer"].get<std::string>().c_str(), threads, peer["threads"].get<int>(),
                peer["openblas_threads"].get<int>());
  }
  if (!json_path.empty()) {
    std::ofstream(json_path) << nlohmann::json{{"cpu", bench::cpu_name()},
                                               {"compiler", bench::compiler_name()},
                                               {"simd", bench::simd_in_use()},
                                               {"gemm", kGemm},
                                               {"threads", threads},
                                               {"variant", variant_name},
                                               {"n_envs", n_envs},
                                               {"samples", st.size()},
                                               {"minibatch", ppo.minibatch_size()},
                                               {"median_s", s.median_us * 1e-6},
                                               {"p99_s", s.p99_us * 1e-6},
                                               {"max_s", s.max_us * 1e-6},
                                               {"samples_per_s", cmoe_sps},
                                               {"peer", peer},
                                               {"ratio", ratio}}
                                    .dump(2)
                             << "\n";
  }
  return 0;
}
