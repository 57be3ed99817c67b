// SPDX-License-Identifier: BSD-3-Clause
// Build an official-size CMoE expert actor (157 -> 512 -> 256 -> 128 -> 12, ELU), save it as
// JSON and as MessagePack, load both back, check the outputs are bit-identical, and time the
// batch-1 forward pass.
//
//     model_roundtrip [output-directory]
#include <cmoe/cmoe.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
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
  const std::string dir = argc > 1 ? argv[1] : ".";
  cmoe::Rng rng(2025);
  const auto actor = cmoe::make_mlp<float>({157, 512, 256, 128, 12}, cmoe::Activation::ELU, rng);
  std::printf("cmoe %s: expert actor %ld parameters (%.2f MB fp32)\n", cmoe::version(),
              static_cast<long>(cmoe::parameter_count(actor)),
              4.0 * static_cast<double>(cmoe::parameter_count(actor)) / 1e6);

  cmoe::Vector<float> obs(157);
  cmoe::fill_normal(rng, obs);
  auto ws = cmoe::make_workspace(actor, 1);
  const cmoe::Vector<float> reference = cmoe::forward(actor, ws, obs);

  for (const char* name : {"expert_actor.json", "expert_actor.msgpack"}) {
    const std::string path = dir + "/" + name;
    const auto t0 = now_ns();
    if (cmoe::Status s = cmoe::io::save_model(actor, path); !s) {
      std::fprintf(stderr, "save failed: %s\n", s.message().c_str());
      return 1;
    }
    const auto t1 = now_ns();
    auto loaded = cmoe::io::load_model<cmoe::Mlp<float>>(path);
    const auto t2 = now_ns();
    if (!loaded) {
      std::fprintf(stderr, "load failed: %s\n", loaded.error().message().c_str());
      return 1;
    }
    auto ws2 = cmoe::make_workspace(loaded.value(), 1);
    const cmoe::Vector<float> out = cmoe::forward(loaded.value(), ws2, obs);
    const bool same = out == reference;
    std::printf("  %-22s %9ld bytes  save %7.1f ms  load %7.1f ms  outputs %s\n", name,
                file_size(path), (t1 - t0) / 1e6, (t2 - t1) / 1e6,
                same ? "bit-identical" : "DIFFER");
    if (!same) return 1;
  }

  // batch-1 latency: 2000 warm-up calls, then 20000 individually timed calls
  for (int i = 0; i < 2000; ++i) cmoe::forward(actor, ws, obs);
  std::vector<double> ns;
  ns.reserve(20000);
  float sink = 0;
  for (int i = 0; i < 20000; ++i) {
    const auto a = now_ns();
    sink += cmoe::forward(actor, ws, obs)(0);
    ns.push_back(static_cast<double>(now_ns() - a));
  }
  std::sort(ns.begin(), ns.end());
  auto q = [&](double p) { return ns[static_cast<std::size_t>(p * (ns.size() - 1))] / 1000.0; };
  std::printf("  batch-1 forward: median %.1f us, p99 %.1f us, max %.1f us (%zu calls)%s\n", q(0.5),
              q(0.99), ns.back() / 1000.0, ns.size(), sink == 12345.f ? " " : "");
  return 0;
}
