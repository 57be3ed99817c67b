// SPDX-License-Identifier: BSD-3-Clause
// Load a CMoE policy file and run it at batch 1, the way a controller would.
//
//     policy_inference [POLICY_FILE | --make DIR]
//
// With a file (e.g. one written by tools/export_checkpoint.py), it is loaded and run. With
// --make DIR (the default, DIR = "."), an official-size CMoE with PyTorch's initialisation is
// created, written to DIR/cmoe_official.json and DIR/cmoe_official.cmoe, and loaded back from
// both; the outputs must be bit-identical. Then: one observation through the policy (action
// mean and gate weights) and the batch-1 latency over 20000 calls.
#include <cmoe/core.hpp>
#include <cmoe/io.hpp>
#include <cmoe/policy.hpp>
#include <cmoe/version.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace {

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

long file_size(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  return in ? static_cast<long>(in.tellg()) : -1;
}

}  // namespace

int main(int argc, char** argv) {
  using Policy = cmoe::ActorCritic<float>;
  std::string file;
  std::string dir = ".";
  if (argc == 3 && std::strcmp(argv[1], "--make") == 0)
    dir = argv[2];
  else if (argc == 2)
    file = argv[1];
  else if (argc != 1) {
    std::fprintf(stderr, "usage: policy_inference [POLICY_FILE | --make DIR]\n");
    return 2;
  }

  cmoe::Rng rng(2025);
  cmoe::Vector<float> obs(0);
  Policy policy;
  if (file.empty()) {
    const Policy made = cmoe::make_actor_critic<float>(cmoe::official_config(), rng);
    obs.resize(made.layout().actor_size);
    cmoe::fill_normal(rng, obs);
    auto ws = cmoe::make_workspace(made, 1, cmoe::WorkspaceKind::Inference);
    const cmoe::Vector<float> reference = cmoe::act(made, ws, obs);
    std::printf("cmoe %s: official CMoE, %ld parameters\n", cmoe::version(),
                static_cast<long>(cmoe::parameter_count(made)));
    for (const char* name : {"cmoe_official.json", "cmoe_official.cmoe"}) {
      const std::string path = dir + "/" + name;
      const auto t0 = now_ns();
      if (cmoe::Status s = cmoe::io::save_model(made, path); !s) {
        std::fprintf(stderr, "save failed: %s\n", s.message().c_str());
        return 1;
      }
      const auto t1 = now_ns();
      auto loaded = cmoe::io::load_model<Policy>(path);
      const auto t2 = now_ns();
      if (!loaded) {
        std::fprintf(stderr, "load failed: %s\n", loaded.error().message().c_str());
        return 1;
      }
      auto ws2 = cmoe::make_workspace(loaded.value(), 1, cmoe::WorkspaceKind::Inference);
      const bool same = cmoe::Vector<float>(cmoe::act(loaded.value(), ws2, obs)) == reference;
      std::printf("  %-20s %9ld bytes  save %7.1f ms  load %7.1f ms  outputs %s\n", name,
                  file_size(path), (t1 - t0) / 1e6, (t2 - t1) / 1e6,
                  same ? "bit-identical" : "DIFFER");
      if (!same) return 1;
      policy = std::move(loaded).value();
    }
  } else {
    auto loaded = cmoe::io::load_model<Policy>(file);
    if (!loaded) {
      std::fprintf(stderr, "%s\n", loaded.error().message().c_str());
      return 1;
    }
    policy = std::move(loaded).value();
    obs.resize(policy.layout().actor_size);
    cmoe::fill_normal(rng, obs);
    std::printf("%s: %s, %ld experts, %ld parameters\n", file.c_str(),
                cmoe::to_string(policy.config.variant), static_cast<long>(policy.n_experts()),
                static_cast<long>(cmoe::parameter_count(policy)));
  }

  // the controller's view: a workspace made once, then one call per tick
  auto ws = cmoe::make_workspace(policy, 1, cmoe::WorkspaceKind::Inference);
  const cmoe::Vector<float> action = cmoe::act(policy, ws, obs);
  const cmoe::Vector<float> gate = cmoe::gate_weights(ws);
  std::printf("  action mean:");
  for (cmoe::Index i = 0; i < action.size(); ++i)
    std::printf(" %.4f", static_cast<double>(action(i)));
  std::printf("\n  gate weights:");
  for (cmoe::Index i = 0; i < gate.size(); ++i) std::printf(" %.4f", static_cast<double>(gate(i)));
  std::printf("\n");

  for (int i = 0; i < 2000; ++i) cmoe::act(policy, ws, obs);
  std::vector<double> ns;
  ns.reserve(20000);
  float sink = 0;
  for (int i = 0; i < 20000; ++i) {
    const auto a = now_ns();
    sink += cmoe::act(policy, ws, obs)(0);
    ns.push_back(static_cast<double>(now_ns() - a));
  }
  std::sort(ns.begin(), ns.end());
  auto q = [&](double p) { return ns[static_cast<std::size_t>(p * (ns.size() - 1))] / 1000.0; };
  std::printf("  batch-1 policy step: median %.1f us, p99 %.1f us, max %.1f us (%zu calls)%s\n",
              q(0.5), q(0.99), ns.back() / 1000.0, ns.size(), sink == 12345.f ? " " : "");
  return 0;
}
