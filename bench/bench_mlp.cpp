// SPDX-License-Identifier: BSD-3-Clause
// Batch-1 and batched latency of cmoe's Mlp at the official expert-actor size
// (157 -> 512 -> 256 -> 128 -> 12, ELU), next to a naive per-layer Eigen version that
// allocates its temporaries, in the same run with the same weights.
//
//     bench_mlp [--calls N] [--cpu K]
#include "common/timing.hpp"

#include <cmoe/nn.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

using namespace cmoe;
using cmoe::bench::now_ns;

namespace {

// The straightforward way: one temporary per layer, expressions evaluated into fresh vectors.
Matrix<float> naive_forward(const Mlp<float>& m, const Matrix<float>& x) {
  Matrix<float> h = x;
  for (Index k = 0; k < m.n_layers(); ++k) {
    const auto& l = m.layers[static_cast<std::size_t>(k)];
    Matrix<float> z = l.W * h;
    z.colwise() += l.b;
    if (k + 1 < m.n_layers()) z = z.unaryExpr([](float v) { return v > 0 ? v : std::exp(v) - 1; });
    h = z;
  }
  return h;
}

template <class F>
bench::LatencyStats time_calls(int calls, F&& f) {
  for (int i = 0; i < calls / 10; ++i) f();
  std::vector<double> ns;
  ns.reserve(static_cast<std::size_t>(calls));
  for (int i = 0; i < calls; ++i) {
    const auto t0 = now_ns();
    f();
    ns.push_back(static_cast<double>(now_ns() - t0));
  }
  return bench::summarize(ns);
}

void row(const char* name, const bench::LatencyStats& s, double per = 1.0) {
  std::printf("| %-34s | %9.2f | %9.2f | %9.2f | %9.2f |\n", name, s.median_us / per,
              s.p99_us / per, s.p999_us / per, s.max_us / per);
}

}  // namespace

int main(int argc, char** argv) {
  int calls = 20000, cpu = -1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--calls")) calls = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--cpu")) cpu = std::atoi(argv[i + 1]);
  }
  const bool pinned = cpu >= 0 && bench::pin_to_cpu(cpu);
  std::printf("cpu: %s%s\ncompiler: %s\nEigen SIMD: %s\n\n", bench::cpu_name().c_str(),
              pinned ? " (pinned)" : "", bench::compiler_name().c_str(),
              bench::simd_in_use().c_str());

  Rng rng(1);
  const Mlp<float> m = make_mlp<float>({157, 512, 256, 128, 12}, Activation::ELU, rng);
  const double bytes = 4.0 * static_cast<double>(parameter_count(m));
  Matrix<float> x1(157, 1), x64(157, 64);
  fill_normal(rng, x1);
  fill_normal(rng, x64);
  auto ws = make_workspace(m, 64);
  volatile float sink = 0;

  std::printf("expert actor: %.0f KB of fp32 weights\n\n", bytes / 1024);
  std::printf("| %-34s | %9s | %9s | %9s | %9s |\n", "variant (us per sample)", "median", "p99",
              "p99.9", "max");
  std::printf("|%s|%s|%s|%s|%s|\n", std::string(36, '-').c_str(), std::string(11, '-').c_str(),
              std::string(11, '-').c_str(), std::string(11, '-').c_str(),
              std::string(11, '-').c_str());
  row("cmoe Mlp, batch 1", time_calls(calls, [&] { sink = sink + forward(m, ws, x1)(0); }));
  row("naive per-layer Eigen, batch 1",
      time_calls(calls, [&] { sink = sink + naive_forward(m, x1)(0); }));
  row("cmoe Mlp, batch 64", time_calls(calls / 20, [&] { sink = sink + forward(m, ws, x64)(0); }),
      64);
  row("naive per-layer Eigen, batch 64",
      time_calls(calls / 20, [&] { sink = sink + naive_forward(m, x64)(0); }), 64);
  return 0;
}
