// SPDX-License-Identifier: BSD-3-Clause
// Inference latency of the official-size CMoE policy step (state estimator, terrain estimator,
// gate, 5 expert actors: 527 -> 12), of each component and of the deploy controller's step, at
// batch 1 warm and cold, with allocations per call; batched throughput at B = 64 and 4096. In
// the same run and with the same weights: LibTorch (when CMake found it: one thread,
// InferenceMode, nn::Sequential modules) and a naive per-layer Eigen version. The machine's
// ceilings are measured first (FMA peak; read bandwidth at the weights' working set and from
// DRAM) and every result is also given as a multiple of its floor.
//
//     bench_policy [--calls N] [--cold-calls N] [--cpu K] [--json FILE]
#include "common/roofline.hpp"
#include "common/timing.hpp"
#include "common/torch_peer.hpp"
#include "support/alloc_counter.hpp"

#include <cmoe/deploy/controller.hpp>
#include <cmoe/deploy/embedded_view.hpp>
#include <cmoe/sim.hpp>
#include <cmoe/policy/actor_critic.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#if defined(CMOE_BENCH_BLAS)
#include <dlfcn.h>
#endif

#ifdef CMOE_BENCH_HAVE_FLAGS_HEADER
#include "bench_build_flags.hpp"
#else
#define CMOE_BENCH_FLAGS "unknown"
#endif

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

// each call after the caches were evicted (the eviction untimed)
template <class F>
bench::LatencyStats time_cold(int calls, bench::CacheFlusher& flusher, F&& f) {
  for (int i = 0; i < 10; ++i) f();
  std::vector<double> ns;
  for (int i = 0; i < calls; ++i) {
    flusher.flush();
    const auto t0 = now_ns();
    f();
    ns.push_back(static_cast<double>(now_ns() - t0));
  }
  return bench::summarize(ns);
}

// heap allocations per call (-1 where this build cannot count them)
template <class F>
double allocations_per_call(F&& f, int calls = 100) {
  if (!test::alloc_counting_available()) return -1;
  f();
  test::AllocationWindow w;
  for (int i = 0; i < calls; ++i) f();
  return static_cast<double>(w.count()) / calls;
}

Index macs(const Linear<float>& l) { return l.W.size(); }
Index macs(const Mlp<float>& m) {
  Index n = 0;
  for (const auto& l : m.layers) n += macs(l);
  return n;
}
Index params(const Linear<float>& l) { return l.W.size() + l.b.size(); }
Index params(const Mlp<float>& m) {
  Index n = 0;
  for (const auto& l : m.layers) n += params(l);
  return n;
}

struct Cost {
  double bytes = 0, flops = 0;  // fp32 weights read, 2 x multiply-adds, per sample
};

struct Row {
  std::string section, name;
  bench::LatencyStats s;
  double per = 1.0;       // samples per call (batched rows)
  double floor_us = 0;    // per call
  double allocs = -1;
  double extra = 0;       // batched rows: samples/s
};

}  // namespace

int main(int argc, char** argv) {
  int calls = 20000, cold_calls = 300, cpu = -1;
  std::string json_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--calls" && i + 1 < argc) calls = std::atoi(argv[++i]);
    else if (a == "--cold-calls" && i + 1 < argc) cold_calls = std::atoi(argv[++i]);
    else if (a == "--cpu" && i + 1 < argc) cpu = std::atoi(argv[++i]);
    else if (a == "--json" && i + 1 < argc) json_path = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_policy [--calls N] [--cold-calls N] [--cpu K] [--json FILE]\n");
      return 2;
    }
  }
  if (calls < 100 || cold_calls < 10) {
    std::fprintf(stderr, "bench_policy: --calls >= 100 and --cold-calls >= 10\n");
    return 2;
  }
  const bool pinned = cpu >= 0 && bench::pin_to_cpu(cpu);
#if defined(CMOE_BENCH_BLAS)
  // Eigen's products go to OpenBLAS here; one thread, as every other row
  if (void* f = dlsym(RTLD_DEFAULT, "openblas_set_num_threads")) reinterpret_cast<void (*)(int)>(f)(1);
  std::printf("Eigen products through BLAS (EIGEN_USE_BLAS), one thread\n");
#endif

  Rng rng(1);
  const ActorCritic<float> m = make_actor_critic<float>(official_config(), rng);
  std::unique_ptr<bench::TorchPeer> torch = bench::make_torch_peer(m);
  std::printf("cpu: %s%s\ncompiler: %s\nflags: %s\nEigen SIMD: %s\npeer: %s\n\n", bench::cpu_name().c_str(),
              pinned ? " (pinned)" : "", bench::compiler_name().c_str(), CMOE_BENCH_FLAGS,
              bench::simd_in_use().c_str(),
              torch ? torch->description().c_str() : "LibTorch not built (CMake did not find Torch)");

  // ---- the network's bytes and FLOPs per sample ----
  const auto& se = m.state_estimator;
  const auto& te = m.terrain_estimator;
  const Cost c_se{4.0 * static_cast<double>(params(se.encoder) + params(se.fc_mu) + params(se.fc_explicit)),
                  2.0 * static_cast<double>(macs(se.encoder) + macs(se.fc_mu) + macs(se.fc_explicit))};
  const Cost c_te{4.0 * static_cast<double>(params(te.encoder) + params(te.fc_mu)),
                  2.0 * static_cast<double>(macs(te.encoder) + macs(te.fc_mu))};
  const Cost c_gate{4.0 * static_cast<double>(params(m.gate.net)), 2.0 * static_cast<double>(macs(m.gate.net))};
  const Cost c_expert{4.0 * static_cast<double>(params(m.actors.experts[0])),
                      2.0 * static_cast<double>(macs(m.actors.experts[0]))};
  const double n_exp = static_cast<double>(m.actors.experts.size());
  const Cost c_step{c_se.bytes + c_te.bytes + c_gate.bytes + n_exp * c_expert.bytes,
                    c_se.flops + c_te.flops + c_gate.flops + n_exp * c_expert.flops};

  // ---- the machine's ceilings ----
  const double peak = bench::fma_peak_gflops();
  const double bw_set = bench::read_bandwidth_gbs(static_cast<std::size_t>(c_step.bytes));
  const double bw_dram = bench::read_bandwidth_gbs(std::size_t(256) << 20, 3);
  std::printf("roofline: FMA peak %.1f GFLOP/s; read bandwidth %.1f GB/s at the step's %.2f MB working set (L3), "
              "%.1f GB/s from DRAM (256 MiB)\n",
              peak, bw_set, c_step.bytes * 1e-6, bw_dram);
  std::printf("policy step: %.2f MB fp32 weights, %.2f MFLOP per sample; floors: %.1f us (L3), %.1f us (DRAM), "
              "%.1f us (FMA peak)\n\n",
              c_step.bytes * 1e-6, c_step.flops * 1e-6, c_step.bytes / bw_set * 1e-3, c_step.bytes / bw_dram * 1e-3,
              c_step.flops / peak * 1e-3);
  std::printf("| %-22s | %10s | %10s |\n| %s | %s | %s |\n", "part (per sample)", "MB fp32", "MFLOP", std::string(22, '-').c_str(),
              std::string(10, '-').c_str(), std::string(10, '-').c_str());
  const std::pair<const char*, const Cost*> parts[] = {{"state estimator", &c_se},  {"terrain estimator", &c_te},
                                                      {"gate", &c_gate},            {"one expert actor", &c_expert},
                                                      {"policy step (5 experts)", &c_step}};
  for (const auto& p : parts) std::printf("| %-22s | %10.3f | %10.3f |\n", p.first, p.second->bytes * 1e-6, p.second->flops * 1e-6);
  std::printf("\n");
  const auto warm_floor = [&](const Cost& c) { return std::max(c.bytes / bw_set, c.flops / peak) * 1e-3; };
  const auto cold_floor = [&](const Cost& c) { return std::max(c.bytes / bw_dram, c.flops / peak) * 1e-3; };

  auto ws = make_workspace(m, 4096, WorkspaceKind::Inference);
  Vector<float> obs(527);
  fill_normal(rng, obs);
  Matrix<float> obs64(527, 64), obs4096(527, 4096);
  fill_normal(rng, obs64);
  fill_normal(rng, obs4096);
  Vector<float> gate(5);
  volatile float sink = 0;

  // ---- agreement: the three implementations on the same weights ----
  const Vector<float> a_cmoe = act(m, ws, obs);
  const Vector<float> a_naive = naive_act(m, obs, gate);
  std::printf("max |cmoe - naive| action difference: %.3g\n", static_cast<double>((a_cmoe - a_naive).cwiseAbs().maxCoeff()));
  double torch_diff = -1;
  Matrix<float> t_out(12, 4096);
  if (torch) {
    torch->act(obs64.data(), 64, t_out.data());
    const Matrix<float> a64 = act(m, ws, obs64);
    torch_diff = static_cast<double>((a64 - t_out.leftCols(64)).cwiseAbs().maxCoeff());
    std::printf("max |cmoe - libtorch| action difference (64 observations): %.3g\n", torch_diff);
  }
  std::printf("\n");

  // ---- the controller ----
  auto net = std::make_shared<const ActorCritic<float>>(m);
  ControllerConfig cc;
  auto made = make_controller(paper_policy_spec(), net, cc);
  if (!made) {
    std::fprintf(stderr, "%s\n", made.error().message().c_str());
    return 1;
  }
  PolicyController controller = std::move(made).value();
  const RobotDescription g1 = g1_description();
  std::vector<double> q(12), qd(12, 0.0);
  for (std::size_t i = 0; i < 12; ++i) q[i] = g1.joints[i].default_position;
  std::vector<float> heights(77, 0.0f);
  Measurement meas;
  meas.joint_positions = q.data();
  meas.joint_velocities = qd.data();
  meas.heights = heights.data();
  meas.command = Eigen::Vector3d(0.8, 0, 0);
  double clock = 0;
  const auto controller_step = [&] {
    clock += 0.02;
    meas.time = meas.heights_time = clock;
    sink = sink + static_cast<float>(controller.step(meas).q(0));
  };

  // ---- batch 1, warm ----
  std::vector<Row> rows;
  const auto add = [&](const std::string& section, const std::string& name, const std::function<void()>& f,
                       double floor_us, bool cold, bench::CacheFlusher* flusher) {
    Row r;
    r.section = section;
    r.name = name;
    r.s = cold ? time_cold(cold_calls, *flusher, f) : time_calls(calls, f);
    r.floor_us = floor_us;
    r.allocs = allocations_per_call(f);
    rows.push_back(r);
  };
  const auto step_cmoe = [&] { sink = sink + act(m, ws, obs)(0); };
  const auto step_naive = [&] { sink = sink + naive_act(m, obs, gate)(0); };
  const auto step_torch = [&] {
    torch->act(obs.data(), 1, t_out.data());
    sink = sink + t_out(0, 0);
  };
  add("batch 1, warm", "cmoe policy step", step_cmoe, warm_floor(c_step), false, nullptr);
  if (torch) add("batch 1, warm", "LibTorch policy step", step_torch, warm_floor(c_step), false, nullptr);
  add("batch 1, warm", "naive per-layer Eigen policy step", step_naive, warm_floor(c_step), false, nullptr);
  add("batch 1, warm", "cmoe controller step (PolicyController)", controller_step, warm_floor(c_step), false, nullptr);
  auto se_ws = make_workspace(m.state_estimator, 1, false);
  add("batch 1, warm", "  state estimator", [&] {
        encode(m.state_estimator, se_ws, obs.head(450));
        sink = sink + se_ws.mu(0, 0);
      }, warm_floor(c_se), false, nullptr);
  auto te_ws = make_workspace(m.terrain_estimator, 1, false);
  add("batch 1, warm", "  terrain estimator", [&] {
        encode(m.terrain_estimator, te_ws, obs.tail(77));
        sink = sink + te_ws.latent(0, 0);
      }, warm_floor(c_te), false, nullptr);
  auto g_ws = make_workspace(m.gate, 1);
  act(m, ws, obs);
  const Vector<float> x157 = ws.policy_input.col(0);
  add("batch 1, warm", "  gate", [&] { sink = sink + forward(m.gate, g_ws, x157)(0); }, warm_floor(c_gate), false,
      nullptr);
  auto e_ws = make_workspace(m.actors.experts[0], 1);
  add("batch 1, warm", "  one expert actor", [&] { sink = sink + forward(m.actors.experts[0], e_ws, x157)(0); },
      warm_floor(c_expert), false, nullptr);

  // ---- reduced-precision weights and gate-sparse inference (the embedded runtime) ----
  const EmbeddedView v32 = make_embedded_view(m);
  const EmbeddedView v16 = make_embedded_view(m, WeightFormat::BF16);
  const EmbeddedView v8 = make_embedded_view(m, WeightFormat::Int8);
  std::vector<float> scratch_store(static_cast<std::size_t>(embedded_scratch_size(v32.network)) + 16);
  float* scratch = reinterpret_cast<float*>((reinterpret_cast<std::uintptr_t>(scratch_store.data()) + 63) & ~std::uintptr_t(63));
  float e_out[12];
  const auto emb = [&](const EmbeddedView& v, float tau) {
    return [&v, tau, scratch, &e_out, &obs, &sink] {
      embedded_act(v.network, scratch, obs.data(), e_out, nullptr, tau);
      sink = sink + e_out[0];
    };
  };
  const auto cost_of = [&](const EmbeddedView& v) {
    return Cost{static_cast<double>(v.weight_bytes()), c_step.flops};
  };
  add("batch 1, warm", "embedded step, fp32 weights", emb(v32, 0.0f), warm_floor(cost_of(v32)), false, nullptr);
  add("batch 1, warm", "embedded step, bf16 weights", emb(v16, 0.0f), warm_floor(cost_of(v16)), false, nullptr);
  add("batch 1, warm", "embedded step, int8 weights", emb(v8, 0.0f), warm_floor(cost_of(v8)), false, nullptr);
  // (gate-sparse rows: the floor is the dense one; what is skipped depends on the gate)
  add("batch 1, warm", "embedded step, fp32, gate-sparse below 0.20", emb(v32, 0.2f), warm_floor(cost_of(v32)), false,
      nullptr);
  add("batch 1, warm", "embedded step, int8, gate-sparse below 0.20", emb(v8, 0.2f), warm_floor(cost_of(v8)), false,
      nullptr);

  // ---- batch 1, cold: the caches evicted before each call ----
  bench::CacheFlusher flusher;
  add("batch 1, cold", "cmoe policy step", step_cmoe, cold_floor(c_step), true, &flusher);
  if (torch) add("batch 1, cold", "LibTorch policy step", step_torch, cold_floor(c_step), true, &flusher);
  add("batch 1, cold", "naive per-layer Eigen policy step", step_naive, cold_floor(c_step), true, &flusher);
  add("batch 1, cold", "cmoe controller step (PolicyController)", controller_step, cold_floor(c_step), true, &flusher);
  add("batch 1, cold", "embedded step, bf16 weights", emb(v16, 0.0f), cold_floor(cost_of(v16)), true, &flusher);
  add("batch 1, cold", "embedded step, int8 weights", emb(v8, 0.0f), cold_floor(cost_of(v8)), true, &flusher);

  // ---- batched ----
  for (const Index B : {Index(64), Index(4096)}) {
    const Matrix<float>& X = B == 64 ? obs64 : obs4096;
    const int n = B == 64 ? std::max(10, calls / 50) : std::max(3, calls / 1000);
    const double fl = c_step.flops * static_cast<double>(B) / peak * 1e-3;  // compute-bound floor
    const std::string sec = "batch " + std::to_string(B);
    Row r;
    r.section = sec;
    r.name = "cmoe policy step";
    r.per = static_cast<double>(B);
    r.s = time_calls(n, [&] { sink = sink + act(m, ws, X)(0, 0); });
    r.floor_us = fl;
    r.allocs = allocations_per_call([&] { sink = sink + act(m, ws, X)(0, 0); }, 3);
    rows.push_back(r);
    if (torch) {
      Row t = r;
      t.name = "LibTorch policy step";
      t.s = time_calls(n, [&] {
        torch->act(X.data(), static_cast<long>(B), t_out.data());
        sink = sink + t_out(0, 0);
      });
      t.allocs = allocations_per_call([&] { torch->act(X.data(), static_cast<long>(B), t_out.data()); }, 3);
      rows.push_back(t);
    }
  }

  // ---- the action error of the reduced formats and of gate-sparse steps, over observations the
  // policy meets: 64 harness robots on the curriculum grid driven by this network for 50 steps
  std::vector<Vector<float>> real_obs;
  {
    SimVecEnvConfig ec;
    ec.n_envs = 64;
    auto env = make_harness_vec_env<float>(ec);
    if (!env) {
      std::fprintf(stderr, "%s\n", env.error().message().c_str());
      return 1;
    }
    Rng erng(7);
    EnvBuffers<float> eb;
    env.value()->reset(erng, eb);
    for (int t = 0; t < 50; ++t) {
      for (Index e = 0; e < ec.n_envs; ++e) real_obs.emplace_back(eb.actor_obs.col(e));
      const Matrix<float> actions = act(m, ws, eb.actor_obs);
      env.value()->step(actions, erng, eb);
    }
  }
  struct ErrRow {
    std::string name;
    double max_err = 0, mean_err = 0, skipped_mean = 0, experts_run = 0;
  };
  std::vector<ErrRow> errs;
  const auto measure = [&](const std::string& name, const EmbeddedView& v, float tau) {
    ErrRow r;
    r.name = name;
    float ref[12], got[12], w[5];
    double sum = 0;
    for (const Vector<float>& o : real_obs) {
      embedded_act(v32.network, scratch, o.data(), ref, w);
      const float skipped = embedded_act(v.network, scratch, o.data(), got, nullptr, tau);
      for (int i = 0; i < 12; ++i) {
        const double d = std::abs(static_cast<double>(got[i]) - ref[i]);
        r.max_err = std::max(r.max_err, d);
        sum += d;
      }
      r.skipped_mean += skipped;
      for (int e = 0; e < 5; ++e) r.experts_run += w[e] >= tau ? 1 : 0;
    }
    const double n = static_cast<double>(real_obs.size());
    r.mean_err = sum / (12 * n);
    r.skipped_mean /= n;
    r.experts_run /= n;
    errs.push_back(r);
  };
  measure("bf16 weights", v16, 0.0f);
  measure("int8 weights", v8, 0.0f);
  double gate_min = 1, gate_max = 0;
  {
    float a_[12], w[5];
    for (const Vector<float>& o : real_obs) {
      embedded_act(v32.network, scratch, o.data(), a_, w);
      for (float x : w) gate_min = std::min(gate_min, static_cast<double>(x)), gate_max = std::max(gate_max, static_cast<double>(x));
    }
  }
  for (float tau : {0.05f, 0.15f, 0.2f}) {
    char nm[64];
    std::snprintf(nm, sizeof nm, "fp32, gate-sparse below %.2f", static_cast<double>(tau));
    measure(nm, v32, tau);
  }
  const double action_scale = g1.action_scale;

  // ---- report ----
  std::string section;
  for (const Row& r : rows) {
    if (r.section != section) {
      section = r.section;
      const bool batched = r.per > 1;
      std::printf("\n%s%s\n", section.c_str(), batched ? " (per call; samples/s from the median)" : " (us)");
      std::printf("| %-44s | %9s | %9s | %9s | %9s | %9s | %8s | %7s |\n", "variant", "median", "p99", "p99.9", "max",
                  batched ? "samples/s" : "floor", "x floor", "allocs");
      std::printf("|%s|-----------|-----------|-----------|-----------|-----------|----------|---------|\n",
                  std::string(46, '-').c_str());
    }
    const double thr = r.per > 1 ? r.per / (r.s.median_us * 1e-6) : 0;
    char allocs[32];
    if (r.allocs < 0) std::snprintf(allocs, sizeof allocs, "n/a");
    else std::snprintf(allocs, sizeof allocs, "%.1f", r.allocs);
    std::printf("| %-44s | %9.2f | %9.2f | %9.2f | %9.2f | %9.0f | %8.2f | %7s |\n", r.name.c_str(), r.s.median_us,
                r.s.p99_us, r.s.p999_us, r.s.max_us, r.per > 1 ? thr : r.floor_us, r.s.median_us / r.floor_us, allocs);
  }
  const auto find = [&](const std::string& sec, const std::string& name) -> const Row* {
    for (const Row& r : rows)
      if (r.section == sec && r.name == name) return &r;
    return nullptr;
  };
  std::printf("\naction error against fp32 over %zu observations from harness robots driven by this network "
              "(action units; the joint targets move by %.2f x this); gate weights seen: %.3f-%.3f\n",
              real_obs.size(), action_scale, gate_min, gate_max);
  std::printf("| %-32s | %10s | %10s | %12s | %12s |\n", "variant", "max |da|", "mean |da|", "experts run", "gate skipped");
  std::printf("|----------------------------------|------------|------------|--------------|--------------|\n");
  for (const ErrRow& r : errs)
    std::printf("| %-32s | %10.3g | %10.3g | %12.2f | %12.4f |\n", r.name.c_str(), r.max_err, r.mean_err, r.experts_run,
                r.skipped_mean);
  std::printf("\n");
  if (const Row* t = find("batch 1, warm", "LibTorch policy step"))
    std::printf("LibTorch / cmoe median at batch 1, warm: %.2f\n", t->s.median_us / find("batch 1, warm", "cmoe policy step")->s.median_us);
  std::printf("naive / cmoe median at batch 1, warm: %.2f\n",
              find("batch 1, warm", "naive per-layer Eigen policy step")->s.median_us / find("batch 1, warm", "cmoe policy step")->s.median_us);
  std::printf("bf16 / fp32 embedded step median at batch 1, warm: %.2f; int8 / fp32: %.2f\n",
              find("batch 1, warm", "embedded step, bf16 weights")->s.median_us /
                  find("batch 1, warm", "embedded step, fp32 weights")->s.median_us,
              find("batch 1, warm", "embedded step, int8 weights")->s.median_us /
                  find("batch 1, warm", "embedded step, fp32 weights")->s.median_us);
  if (const Row* t = find("batch 4096", "LibTorch policy step"))
    std::printf("cmoe / LibTorch throughput at B = 4096: %.2f\n", t->s.median_us / find("batch 4096", "cmoe policy step")->s.median_us);

  if (!json_path.empty()) {
    nlohmann::json j;
    j["cpu"] = bench::cpu_name();
    j["compiler"] = bench::compiler_name();
    j["flags"] = CMOE_BENCH_FLAGS;
    j["simd"] = bench::simd_in_use();
    j["peer"] = torch ? torch->description() : std::string("none");
    j["pinned"] = pinned;
    j["fma_peak_gflops"] = peak;
    j["bandwidth_working_set_gbs"] = bw_set;
    j["bandwidth_dram_gbs"] = bw_dram;
    j["step_weight_bytes"] = c_step.bytes;
    j["step_flops"] = c_step.flops;
    for (const auto& p : parts) j["parts"].push_back({{"name", p.first}, {"weight_bytes", p.second->bytes}, {"flops", p.second->flops}});
    j["max_abs_diff_naive"] = (a_cmoe - a_naive).cwiseAbs().maxCoeff();
    j["max_abs_diff_libtorch"] = torch_diff;
    for (const ErrRow& r : errs)
      j["action_error"].push_back({{"name", r.name}, {"max_abs", r.max_err}, {"mean_abs", r.mean_err},
                                   {"experts_run", r.experts_run}, {"gate_skipped", r.skipped_mean}});
    j["action_error_observations"] = real_obs.size();
    for (const Row& r : rows)
      j["results"].push_back({{"section", r.section}, {"name", r.name}, {"median_us", r.s.median_us},
                              {"p99_us", r.s.p99_us}, {"p999_us", r.s.p999_us}, {"max_us", r.s.max_us},
                              {"samples", r.s.samples}, {"batch", r.per}, {"floor_us", r.floor_us},
                              {"x_floor", r.s.median_us / r.floor_us}, {"allocations_per_call", r.allocs}});
    std::ofstream(json_path) << j.dump(2) << "\n";
  }
  // the timings mean something only if the implementations compute the same policy
  const double naive_diff = static_cast<double>((a_cmoe - a_naive).cwiseAbs().maxCoeff());
  if (!(naive_diff <= 1e-5) || (torch && !(torch_diff <= 1e-5))) {
    std::fprintf(stderr, "bench_policy: the implementations disagree (naive %.3g, libtorch %.3g)\n", naive_diff,
                 torch_diff);
    return 1;
  }
  return 0;
}
