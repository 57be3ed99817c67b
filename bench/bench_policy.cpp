// SPDX-License-Identifier: BSD-3-Clause
// Batch-1 latency of the official-size CMoE policy step (state estimator, terrain estimator,
// gate, 5 expert actors: 527 -> 12) and of each component, next to a naive per-layer Eigen
// version of the same network with the same weights, in the same run. Batched throughput at
// B = 64 as well.
//
//     bench_policy [--calls N] [--cpu K] [--json FILE]
#include "common/timing.hpp"

#include <cmoe/policy/actor_critic.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

using namespace cmoe;
using cmoe::bench::now_ns;

namespace {

// The straightforward translation of the authors' act_inference: every layer and every
// concatenation evaluated into a fresh vector.
Vector<float> naive_mlp(const Mlp<float>& m, const Vector<float>& x) {
  Vector<float> h = x;
  for (Index k = 0; k < m.n_layers(); ++k) {
    const auto& l = m.layers[static_cast<std::size_t>(k)];
    Vector<float> z = l.W * h + l.b;
    if (m.activation(k) == Activation::ELU)
      z = z.unaryExpr([](float v) { return v > 0 ? v : std::exp(v) - 1; });
    h = z;
  }
  return h;
}

Vector<float> naive_act(const ActorCritic<float>& m, const Vector<float>& obs,
                        Vector<float>& gate) {
  const auto& se = m.state_estimator;
  const Vector<float> h = naive_mlp(se.encoder, obs.head(450));
  const Vector<float> mu = se.fc_mu.W * h + se.fc_mu.b;
  const Vector<float> v = se.fc_explicit.W * h + se.fc_explicit.b;
  const Vector<float> th = naive_mlp(m.terrain_estimator.encoder, obs.tail(77));
  const Vector<float> ze = m.terrain_estimator.fc_mu.W * th + m.terrain_estimator.fc_mu.b;
  Vector<float> x(157);
  x << obs.head(45), v, mu, obs.tail(77), ze;
  const Vector<float> logits = naive_mlp(m.gate.net, x);
  gate = (logits.array() - logits.maxCoeff()).exp();
  gate /= gate.sum();
  Vector<float> out = Vector<float>::Zero(12);
  for (std::size_t i = 0; i < m.actors.experts.size(); ++i)
    out += gate(static_cast<Index>(i)) * naive_mlp(m.actors.experts[i], x);
  return out;
}

template <class F>
bench::LatencyStats time_calls(int calls, F&& f) {
  for (int i = 0; i < calls / 10 + 10; ++i) f();
  std::vector<double> ns;
  ns.reserve(static_cast<std::size_t>(calls));
  for (int i = 0; i < calls; ++i) {
    const auto t0 = now_ns();
    f();
    ns.push_back(static_cast<double>(now_ns() - t0));
  }
  return bench::summarize(ns);
}

struct Row {
  std::string name;
  bench::LatencyStats s;
  double per = 1.0;
};

}  // namespace

int main(int argc, char** argv) {
  int calls = 20000, cpu = -1;
  std::string json_path;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--calls")) calls = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--cpu")) cpu = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--json")) json_path = argv[i + 1];
  }
  const bool pinned = cpu >= 0 && bench::pin_to_cpu(cpu);
  std::printf("cpu: %s%s\ncompiler: %s\nEigen SIMD: %s\n\n", bench::cpu_name().c_str(),
              pinned ? " (pinned)" : "", bench::compiler_name().c_str(),
              bench::simd_in_use().c_str());

  Rng rng(1);
  const ActorCritic<float> m = make_actor_critic<float>(official_config(), rng);
  auto ws = make_workspace(m, 64, WorkspaceKind::Inference);
  Vector<float> obs(527);
  fill_normal(rng, obs);
  Matrix<float> obs64(527, 64);
  fill_normal(rng, obs64);
  Vector<float> gate(5);
  volatile float sink = 0;

  // the two implementations agree on these weights
  const Vector<float> a = act(m, ws, obs);
  const Vector<float> b = naive_act(m, obs, gate);
  std::printf("max |cmoe - naive| action difference: %.3g\n",
              static_cast<double>((a - b).cwiseAbs().maxCoeff()));

  Index inference_params = parameter_count(m.state_estimator.encoder) +
                           parameter_count(m.state_estimator.fc_mu) +
                           parameter_count(m.state_estimator.fc_explicit) +
                           parameter_count(m.terrain_estimator.encoder) +
                           parameter_count(m.terrain_estimator.fc_mu) + parameter_count(m.gate);
  for (const auto& e : m.actors.experts) inference_params += parameter_count(e);
  std::printf("policy step weights: %ld parameters, %.2f MB fp32\n\n",
              static_cast<long>(inference_params), 4e-6 * static_cast<double>(inference_params));

  std::vector<Row> rows;
  rows.push_back(
      {"cmoe policy step, batch 1", time_calls(calls, [&] { sink = sink + act(m, ws, obs)(0); })});
  rows.push_back({"naive per-layer Eigen, batch 1",
                  time_calls(calls, [&] { sink = sink + naive_act(m, obs, gate)(0); })});
  auto se_ws = make_workspace(m.state_estimator, 1, false);
  rows.push_back({"  state estimator encoder", time_calls(calls, [&] {
                    encode(m.state_estimator, se_ws, obs.head(450));
                    sink = sink + se_ws.mu(0, 0);
                  })});
  auto te_ws = make_workspace(m.terrain_estimator, 1, false);
  rows.push_back({"  terrain estimator encoder", time_calls(calls, [&] {
                    encode(m.terrain_estimator, te_ws, obs.tail(77));
                    sink = sink + te_ws.latent(0, 0);
                  })});
  auto g_ws = make_workspace(m.gate, 1);
  const Vector<float> x157 = ws.policy_input.col(0);
  rows.push_back(
      {"  gate", time_calls(calls, [&] { sink = sink + forward(m.gate, g_ws, x157)(0); })});
  auto e_ws = make_workspace(m.actors.experts[0], 1);
  rows.push_back({"  one expert actor", time_calls(calls, [&] {
                    sink = sink + forward(m.actors.experts[0], e_ws, x157)(0);
                  })});
  rows.push_back({"cmoe policy step, batch 64 (per sample)",
                  time_calls(calls / 40, [&] { sink = sink + act(m, ws, obs64)(0); }), 64.0});

  std::printf("| %-40s | %8s | %8s | %8s | %8s |\n", "variant (us)", "median", "p99", "p99.9",
              "max");
  std::printf("|%s|----------|----------|----------|----------|\n", std::string(42, '-').c_str());
  for (const auto& r : rows)
    std::printf("| %-40s | %8.2f | %8.2f | %8.2f | %8.2f |\n", r.name.c_str(),
                r.s.median_us / r.per, r.s.p99_us / r.per, r.s.p999_us / r.per, r.s.max_us / r.per);
  std::printf("\nnaive / cmoe median ratio at batch 1: %.2f\n",
              rows[1].s.median_us / rows[0].s.median_us);

  if (!json_path.empty()) {
    std::ofstream f(json_path);
    f << "{\"cpu\": \"" << bench::cpu_name() << "\", \"compiler\": \"" << bench::compiler_name()
      << "\", \"simd\": \"" << bench::simd_in_use() << "\", \"results\": [";
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const auto& r = rows[i];
      f << (i ? ", " : "") << "{\"name\": \"" << r.name
        << "\", \"median_us\": " << r.s.median_us / r.per << ", \"p99_us\": " << r.s.p99_us / r.per
        << ", \"p999_us\": " << r.s.p999_us / r.per << ", \"max_us\": " << r.s.max_us / r.per
        << ", \"samples\": " << r.s.samples << "}";
    }
    f << "]}\n";
  }
  return 0;
}
