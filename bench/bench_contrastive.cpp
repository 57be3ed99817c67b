// SPDX-License-Identifier: BSD-3-Clause
// Sinkhorn-Knopp and the CMoE contrastive loss at the official minibatch (B = 24576, K = 32,
// projectors 5 -> 128 -> 64 -> 16 and 93 -> 128 -> 64 -> 16), forward and forward + backward,
// one thread, next to PyTorch running the authors' functions (bench/torch_contrastive.py) in
// the same invocation when /usr/bin/python3 has torch.
//
//     bench_contrastive [--reps N] [--cpu K] [--no-torch] [--json FILE]
#include "common/timing.hpp"

#include <cmoe/contrastive.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

using namespace cmoe;
using cmoe::bench::now_ns;

namespace {

template <class F>
bench::LatencyStats time_calls(int reps, F&& f) {
  for (int i = 0; i < 3; ++i) f();
  std::vector<double> ns;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = now_ns();
    f();
    ns.push_back(static_cast<double>(now_ns() - t0));
  }
  return bench::summarize(ns);
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 30, cpu = -1;
  bool torch = true;
  std::string json_path;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--reps") && i + 1 < argc)
      reps = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--cpu") && i + 1 < argc)
      cpu = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--json") && i + 1 < argc)
      json_path = argv[++i];
    else if (!std::strcmp(argv[i], "--no-torch"))
      torch = false;
  }
  const bool pinned = cpu >= 0 && bench::pin_to_cpu(cpu);
  std::printf("cpu: %s%s\ncompiler: %s\nEigen SIMD: %s\n\n", bench::cpu_name().c_str(),
              pinned ? " (pinned)" : "", bench::compiler_name().c_str(),
              bench::simd_in_use().c_str());

  const Index B = 24576, K = 32;
  Rng rng(1);
  ContrastiveHead<float> head(5, 93, {128, 64}, {128, 64}, 16, K);
  init_default(head, rng);
  normalize_prototypes(head);
  Matrix<float> w(5, B), h(93, B), z(16, B), c(16, K);
  fill_uniform(rng, w, 0.0, 1.0);
  for (Index j = 0; j < B; ++j) w.col(j) /= w.col(j).sum();
  fill_normal(rng, h);
  fill_normal(rng, z);
  fill_normal(rng, c);
  l2_normalize<float>(z, z);
  l2_normalize<float>(c, c);
  const Matrix<float> scores = c.transpose() * z;  // cosines (K x B)
  Matrix<float> q(K, B);
  auto sws = make_sinkhorn_workspace<float>(K, B);
  auto ws = make_workspace(head, B);
  ContrastiveHeadGrad<float> grad(head);
  ContrastiveOptions opts;
  volatile double sink = 0;

  struct Row {
    const char* name;
    bench::LatencyStats s;
    const char* torch_key;
  };
  std::vector<Row> rows = {
      {"sinkhorn (K = 32, B = 24576)",
       time_calls(reps, [&] { sink = sink + sinkhorn<float>(scores, q, sws).row_error; }),
       "sinkhorn"},
      {"contrastive loss, forward",
       time_calls(
           reps,
           [&] { sink = sink + contrastive_loss<float>(head, ws, w, h, opts, nullptr).loss; }),
       "loss_forward"},
      {"contrastive loss, forward + backward",
       time_calls(reps,
                  [&] {
                    set_zero(grad);
                    sink = sink + contrastive_loss<float>(head, ws, w, h, opts, &grad).loss;
                  }),
       "loss_forward_backward"},
  };

  nlohmann::json peer;
  if (torch) {
    const std::string cmd = std::string("/usr/bin/python3 ") + CMOE_BENCH_DIR +
                            "/torch_contrastive.py 1 " + std::to_string(reps) + " 2>/dev/null";
    if (FILE* p = popen(cmd.c_str(), "r")) {
      std::string out;
      char buf[4096];
      while (std::fgets(buf, sizeof buf, p)) out += buf;
      if (pclose(p) == 0) peer = nlohmann::json::parse(out, nullptr, false);
    }
    if (peer.is_discarded() || !peer.is_object()) {
      std::printf("PyTorch peer unavailable (needs /usr/bin/python3 with torch); cmoe only\n\n");
      peer = nlohmann::json();
    }
  }
  std::printf("| %-38s | %10s | %10s | %10s | %12s | %8s |\n", "one thread, ms", "cmoe med",
              "cmoe p99", "cmoe max", "PyTorch med", "ratio");
  std::printf(
      "|----------------------------------------|------------|------------|------------|-----------"
      "---|----------|\n");
  nlohmann::json results = nlohmann::json::array();
  for (const auto& r : rows) {
    const double med = r.s.median_us / 1000.0;
    double tmed = 0;
    if (peer.is_object()) tmed = peer[r.torch_key]["median_ms"].get<double>();
    std::printf("| %-38s | %10.2f | %10.2f | %10.2f | %12s | %8s |\n", r.name, med,
                r.s.p99_us / 1000.0, r.s.max_us / 1000.0,
                tmed > 0 ? std::to_string(tmed).substr(0, 7).c_str() : "-",
                tmed > 0 ? (std::to_string(tmed / med).substr(0, 5) + "x").c_str() : "-");
    results.push_back({{"name", r.name},
                       {"cmoe_median_ms", med},
                       {"cmoe_p99_ms", r.s.p99_us / 1000.0},
                       {"cmoe_max_ms", r.s.max_us / 1000.0},
                       {"torch_median_ms", tmed}});
  }
  if (peer.is_object())
    std::printf("\npeer: %s, %d thread(s); ratio = PyTorch median / cmoe median\n",
                peer["peer"].get<std::string>().c_str(), peer["threads"].get<int>());
  if (!json_path.empty()) {
    std::ofstream(json_path) << nlohmann::json{{"cpu", bench::cpu_name()},
                                               {"compiler", bench::compiler_name()},
                                               {"simd", bench::simd_in_use()},
                                               {"results", results},
                                               {"peer", peer}}
                                    .dump(2)
                             << "\n";
  }
  return 0;
}
